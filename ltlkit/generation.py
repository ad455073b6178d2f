"""Verified generation end to end: instruction → formula → samples → smoothing → monitor.

:func:`generate` is the one call a user needs. Neural models propose, the formal side decides:

1. the formula comes from ``formula=``, or from the instruction through the grammar-constrained
   instruction→LTL decoder of a trained run, or the zero-shot template classifier; in a
   workspace other than the kitchen, from :func:`ltlkit.translate` over its regions;
2. the adversarial generator draws ``n_samples`` trajectories (when a trained generator is
   given or cached);
3. every sample is projected onto the velocity and acceleration bounds (OSQP, one batch) and
   checked by the Monitor (one batch);
4. the verified sample closest to the generator's mean is returned (source ``"generator"``);
   if none verifies, the smoothed samples, all in one batch, take up to ``refine_steps``
   line-searched steps on the differentiable satisfaction surrogate
   (:func:`ltlkit.neural.evaluation.surrogate.refine`: gradient smoothed along time,
   temperature annealed, each step projected onto the velocity and acceleration bounds by the
   smoother); a sample whose exact robustness reaches :data:`REFINE_MARGIN` is checked by the
   Monitor at once, and the first step that certifies one ends the refinement: the certified
   one closest to its raw self is returned (``"refined"``; ``Generation.displacement`` says
   how far it moved, at most :data:`REFINE_MAX_DISPLACEMENT`: a sample that must move further
   is not refined but left to the later stages). If none verifies, the repair loop
   (keep-in-cell constraints, :func:`ltlkit.synthesis.project`) runs on the best samples
   that satisfy the formula as drawn (``"repaired"``), then the best samples are pulled
   toward the product-automaton plan (``(1 - w)·sample + w·plan``, the smallest weight that
   verifies: ``"blended"``, with ``w`` in ``Generation.blend_weight``), then the plan itself
   is smoothed by the repair loop (``"planner"``). A stage that finds nothing (the repair
   loop raising :class:`~ltlkit.errors.InfeasibleError`, say) adds its reason and the next
   stage runs; if nothing verifies, :class:`~ltlkit.errors.InfeasibleError` lists what each
   stage found. Samples with non-finite points are dropped (and counted in the reasons).

Whatever is returned carries a :class:`~ltlkit.certificate.Certificate` that ``ltlkit check
--certificate`` re-verifies independently.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ltlkit._fallbacks import (
    BLEND_WEIGHTS,
    SOURCES,
    Found,
    Job,
    Source,
    blend,
    distance,
    plan_itself,
    plan_route,
    repair,
)
from ltlkit._instruction import formula_for
from ltlkit._types import Semantics
from ltlkit.certificate import Certificate
from ltlkit.errors import ConfigError, FormulaError, InfeasibleError
from ltlkit.formula import Formula
from ltlkit.trajectory import Trajectory
from ltlkit.workspace import Workspace, validate_start

__all__ = ["BLEND_WEIGHTS", "REFINE_MARGIN", "REFINE_MAX_DISPLACEMENT", "SOURCES", "Generation",
           "Source", "generate"]

log = logging.getLogger(__name__)



@dataclass(frozen=True)
class Generation:
    """A verified trajectory, where it came from, and the evidence.

    ``source`` is one of :data:`SOURCES` (see :data:`Source`). ``counts`` has ``samples``
    (drawn), ``satisfied_raw`` (samples satisfying the formula as drawn),
    ``satisfied_smoothed`` (after projection onto the bounds), ``repair_tries`` and, when a
    sample was pulled toward the plan, ``blend_weight_pct``; ``timings`` has seconds per stage.
    ``blend_weight`` is the plan's weight ``w`` of a ``"blended"`` result (None otherwise).
    When refinement ran, ``counts`` also has ``refined`` (samples moved),
    ``satisfied_refined`` (of those, certified within :data:`REFINE_MAX_DISPLACEMENT` when it
    stopped) and ``refine_steps`` (steps taken); ``timings["refine"]``.
    """

    formula: Formula
    trajectory: Trajectory
    source: Source
    certificate: Certificate
    counts: dict[str, int] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    instruction: str | None = None
    task: str | None = None  # the NatSGLD task label, when the formula came from an intent
    formula_source: str = "given"  # "given" | "decoder" | "zero-shot" | "session" | "translate"
    workspace: Workspace | None = None  # where the trajectory was certified
    blend_weight: float | None = None  # the plan's weight w of a "blended" result
    # mean per-step distance (workspace units) of the certified trajectory from the raw sample
    # it came from (None for the planner)
    displacement: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (the trajectory itself is saved separately)."""
        return {"instruction": self.instruction, "task": self.task,
                "formula": str(self.formula), "formula_source": self.formula_source,
                "source": self.source, "blend_weight": self.blend_weight,
                "displacement": (None if self.displacement is None
                                 else round(self.displacement, 4)),
                "counts": dict(self.counts),
                "timings": {k: round(v, 4) for k, v in self.timings.items()},
                "certificate": self.certificate.to_dict()}


def generate(instruction: str | None = None, *, formula: str | Formula | None = None,
             workspace: Workspace | str | Path | None = None, start: Any = (0.1, 0.1),
             n_samples: int = 16, vmax: float = 1.0, amax: float = 4.0, dt: float = 0.1,
             semantics: Semantics = "finite", model: Any = None,
             horizon: int = 50, refine_steps: int = 40, session: Any = None,
             start_ms: float | None = None, seed: int | None = None,
             gesture: Any = None) -> Generation:
    """Generate a trajectory that provably satisfies the instruction's (or given) formula.

    ``model`` is a trained run directory (``ltlkit train``), an object with
    ``sample(task, speech, start, n_samples) -> (n, T, d)``, or None: then the default cached
    run is used if present, else the planner alone proposes. ``refine_steps`` bounds the
    guided refinement's gradient steps per sample (0: no refinement). Raises
    :class:`~ltlkit.errors.ConfigError` for a bad ``start``
    (:func:`~ltlkit.workspace.validate_start`, the planner's and the CLI's check too) and
    :class:`~ltlkit.errors.InfeasibleError` with each stage's finding when nothing verifies.

    ``session`` (a :class:`~ltlkit.neural.intent.SessionContext`: earlier utterances, the
    robot's actions; ``start_ms`` the instruction's start time) makes the instruction the next
    utterance of that session: the task comes from
    :meth:`~ltlkit.neural.intent.IntentClassifier.for_sessions`, and a decoder's formula is
    kept only when it is that task's template (else the task's template is used, source
    "session").

    ``gesture`` (pose keypoints ``(F, 18, 3)``: x, y in workspace coordinates and a
    confidence, OpenPose COCO-18 order, as seen from above) tells what a deictic instruction
    means: "dice this one here" pointing at the onion is CuttingOnion
    (:mod:`ltlkit.neural.pointing`). It is read for kitchen-task instructions; a formula or a
    translated instruction ignores it. Bad keypoints raise :class:`~ltlkit.errors.DataError`.

    ``seed`` seeds the generator's noise (a model whose ``sample`` takes ``seed=``): the same
    seed gives the same samples, and so the same result (None: torch's global stream).
    """
    if instruction is None and formula is None:
        raise FormulaError("generate needs an instruction or a formula")
    ws = Workspace.resolve(workspace if workspace is not None else "kitchen")
    start_pt = validate_start(ws, start)
    _check_settings(horizon, vmax, amax, dt, n_samples)
    if isinstance(refine_steps, bool) or not isinstance(refine_steps, int) \
            or not 0 <= refine_steps <= MAX_REFINE_STEPS:
        raise ConfigError(f"refine_steps must be an integer in [0, {MAX_REFINE_STEPS}], "
                          f"got {refine_steps!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)
                             or not 0 <= seed < 2**63):
        raise ConfigError(f"seed must be an integer in [0, 2**63), got {seed!r}")
    if gesture is not None:
        from ltlkit.neural.pointing import check_gesture

        gesture = check_gesture(gesture)
    timings: dict[str, float] = {}
    counts = {"samples": 0, "satisfied_raw": 0, "satisfied_smoothed": 0, "repair_tries": 0}
    reasons: list[str] = []

    t0 = time.perf_counter()
    bundle = _resolve_model(model)
    spec, task, formula_source = formula_for(instruction, formula, bundle, ws, session,
                                              start_ms, gesture)
    timings["formula"] = time.perf_counter() - t0
    job = Job(spec, ws, vmax, amax, dt, semantics)

    samples = _draw(bundle, task, instruction, start_pt, n_samples, horizon, timings, reasons,
                    ws, seed, spec)
    if samples is not None:
        counts["samples"] = len(samples)
        found, smoothed = _verified_sample(job, samples, counts, timings, reasons)
        origin = samples  # the raw sample each candidate came from
        if found is None and refine_steps > 0:
            found, refined, moved = _refined(job, samples, smoothed, refine_steps, counts,
                                             timings, reasons)
            if refined is not None:  # repair and blend candidates too
                origin = np.concatenate([samples, samples[moved]])
                samples = np.concatenate([samples, refined])
        if found is None:
            found = repair(job, samples, origin, counts, timings, reasons)
        if found is not None:
            return _result(job, found, instruction, task, formula_source, counts, timings)
    route = plan_route(job, start_pt, samples.shape[1] if samples is not None else horizon,
                       timings, reasons)
    if route is not None and samples is not None:
        blended = blend(job, samples, origin, route, counts, timings, reasons)
        if blended is not None:
            return _result(job, blended, instruction, task, formula_source, counts, timings)
    planned = plan_itself(job, route, timings, reasons) if route is not None else None
    if planned is not None:
        return _result(job, planned, instruction, task, formula_source, counts, timings)
    where = ", ".join(f"{v:g}" for v in start_pt)
    raise InfeasibleError(f"no verified trajectory for {spec} from ({where})", reasons)


def _check_settings(horizon: int, vmax: float, amax: float, dt: float, n_samples: int) -> None:
    """ConfigError naming the setting, before any work: the smoother's ranges for ``dt``,
    ``vmax`` and ``amax`` (a bad one would otherwise surface as "no verified trajectory")."""
    from ltlkit.synthesis.smoother import SmootherConfig

    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
        raise ConfigError(f"n_samples must be a positive integer, got {n_samples!r}")
    SmootherConfig(horizon, dt, vmax, amax).check_ranges()


# -- stages ----------------------------------------------------------------------------------
def _resolve_model(model: Any) -> Any:
    """A run directory or bundle object, or the default cached run, or None."""
    if model is None or isinstance(model, (str, Path)):
        try:
            from ltlkit.neural.bundle import ModelBundle

            return ModelBundle.open(model)
        except ImportError as exc:  # the neural extra is optional
            log.info("neural models unavailable (%s); planner only", exc)
            return None
    return model


def _draw(bundle: Any, task: str | None, instruction: str | None, start: np.ndarray, n: int,
          horizon: int, timings: dict[str, float], reasons: list[str],
          ws: Workspace | None = None, seed: int | None = None,
          spec: Formula | None = None) -> np.ndarray | None:
    """The generator's samples ``(n, T, d)`` from ``start``; a generator whose ``sample``
    takes ``workspace=`` is shown the layout (its scene), one that takes ``formula=`` the
    formula being certified (a grounded model reads where its propositions are in ``ws``),
    one that takes ``seed=`` the seed."""
    sample = getattr(bundle, "sample", None)
    if sample is None or task is None:
        reasons.append("generator: no trained generator, or no task for this formula; skipped")
        return None
    t0 = time.perf_counter()
    if instruction:
        from ltlkit.neural.bundle import shared_embedder

        speech = shared_embedder().encode([instruction])[0]  # (E,)
    else:
        speech = None
    import inspect

    try:
        params = inspect.signature(sample).parameters
    except (TypeError, ValueError):  # a builtin without a signature
        params = {}  # type: ignore[assignment]
    extra: dict[str, Any] = {}
    if "workspace" in params:
        extra["workspace"] = ws
    if "seed" in params and seed is not None:
        extra["seed"] = seed
    if "formula" in params and spec is not None:
        extra["formula"] = spec
    drawn = sample(task, speech, start, n, **extra)
    timings["sample"] = time.perf_counter() - t0
    if drawn is None:
        reasons.append("generator: no trained generator; skipped")
        return None
    out = np.asarray(drawn, dtype=float)  # (n, T, d)
    if out.ndim != 3 or out.shape[0] == 0:
        reasons.append(f"generator: returned shape {out.shape}, expected (n, T, d)")
        return None
    finite = np.isfinite(out).all(axis=(1, 2))  # (n,)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        reasons.append(f"generator: {len(bad)}/{len(out)} samples have non-finite points "
                       f"(first: sample {int(bad[0])}); dropped")
        if not finite.any():
            return None
        out = out[finite]
    out = out.copy()
    out[:, 0] = start  # the robot is where it is
    return out


def _verified_sample(job: Job, samples: np.ndarray, counts: dict[str, int],
                     timings: dict[str, float], reasons: list[str]
                     ) -> tuple[Found | None, np.ndarray]:
    """The verified smoothed sample closest to the samples' mean, and every smoothed sample
    ``(n, T, d)``."""
    from ltlkit.monitor import Monitor
    from ltlkit.synthesis import Smoother

    monitor = Monitor(job.formula, job.semantics, aps=job.ws.aps)
    counts["satisfied_raw"] = int(monitor.check_batch(job.ws.label(samples)).satisfied.sum())
    t0 = time.perf_counter()
    smoothed = Smoother(samples.shape[1], job.dt, job.vmax, job.amax).project(samples)
    timings["smooth"] = time.perf_counter() - t0
    points = np.asarray(smoothed.points)  # (n, T, d)
    ok = monitor.check_batch(job.ws.label(points)).satisfied
    counts["satisfied_smoothed"] = int(ok.sum())
    timings["monitor"] = time.perf_counter() - t0 - timings["smooth"]
    if not ok.any():
        reasons.append(f"generator: {counts['satisfied_raw']}/{len(samples)} samples satisfied "
                       f"{job.formula} as drawn, 0 after smoothing to vmax={job.vmax}, "
                       f"amax={job.amax}")
        return None, points
    mean = samples.mean(axis=0)  # (T, d)
    dist = np.linalg.norm(points - mean, axis=-1).mean(axis=-1)  # (n,)
    best = int(np.argmin(np.where(ok, dist, np.inf)))
    status = smoothed.statuses[best] if len(smoothed.statuses) > best else smoothed.status
    return Found(Trajectory(points[best], dt=job.dt), "generator", 0, (f"osqp:{status}",),
                  displacement=distance(points[best], samples[best])), points


#: the most guided-refinement steps one call may ask for (bounds the work)
MAX_REFINE_STEPS = 200


#: the most a ``"refined"`` result may move from its raw sample: mean per-step distance, in
#: workspace units (the kitchen is the unit square). A refinement moves a sample by less than
#: the generator's own error (its ADE to the demonstrations is 0.07-0.08 on held-out layouts)
#: and a quarter of the kitchen's smallest region widths (about 0.2); a sample that would
#: have to move further is not the generator's proposal corrected but something else, and
#: goes on to the repair and blending stages (``"blended"`` reports the plan's weight).
REFINE_MAX_DISPLACEMENT = 0.05
#: the exact robustness (workspace units) a refined sample must reach before the Monitor
#: checks it: its points then sit this far inside the regions it must reach and outside
#: those it must avoid, not on a border where the labelling flips
REFINE_MARGIN = 0.01


def _refined(job: Job, samples: np.ndarray, smoothed: np.ndarray, steps: int,
             counts: dict[str, int], timings: dict[str, float], reasons: list[str]
             ) -> tuple[Found | None, np.ndarray | None, np.ndarray]:
    """Guided refinement of every smoothed sample at once
    (:func:`ltlkit.neural.evaluation.surrogate.refine`): line-searched steps on the
    satisfaction surrogate inside the bounds (exact per-axis box bounds, so no smoothing
    after), at most :data:`REFINE_MAX_DISPLACEMENT` from the raw sample; it stops at the
    first step where the Monitor certifies one. Returns the certified one closest to its raw
    sample, the moved samples (candidates for repair and blending) and their indices in
    ``samples``."""
    from ltlkit.monitor import Monitor
    from ltlkit.synthesis.smoother import motion_stats

    try:
        from ltlkit.neural.evaluation.surrogate import Surrogate, refine
    except ImportError as exc:  # the neural extra (torch) is optional
        reasons.append(f"refine: the surrogate needs torch ({exc}); skipped")
        return None, None, np.zeros(0, dtype=int)
    monitor = Monitor(job.formula, job.semantics, aps=job.ws.aps)

    def accept(points: np.ndarray) -> np.ndarray:  # (m, T, d) -> (m,)
        speed, accel = motion_stats(points, job.dt)
        inside = (speed <= job.vmax * (1 + 1e-12)) & (accel <= job.amax * (1 + 1e-12))
        return monitor.check_batch(job.ws.label(points)).satisfied & inside

    t0 = time.perf_counter()
    try:
        result = refine(smoothed, Surrogate(job.formula, job.ws), dt=job.dt, vmax=job.vmax,
                        amax=job.amax, steps=steps, margin=REFINE_MARGIN, origin=samples,
                        max_displacement=REFINE_MAX_DISPLACEMENT, accept=accept)
    finally:
        timings["refine"] = time.perf_counter() - t0
    moved = np.flatnonzero(result.moved)
    counts["refined"] = len(moved)
    counts["refine_steps"] = result.steps
    assert result.accepted is not None  # accept was given
    ok = result.accepted & (result.displacement <= REFINE_MAX_DISPLACEMENT)
    counts["satisfied_refined"] = int(ok.sum())
    if len(moved) == 0:
        reasons.append("refine: every sample already clears the surrogate's margin; nothing "
                       "to refine")
        return None, None, moved
    # candidates for repair and blending: moved, and still within the bound (one beyond it is
    # no longer this sample: it must not come back as "repaired")
    moved = moved[result.displacement[moved] <= REFINE_MAX_DISPLACEMENT]
    candidates = result.points[moved]  # (m, T, d)
    if not ok.any():
        far = counts["refined"] - len(moved)
        reasons.append(f"refine: {len(moved)} samples took up to {result.steps} surrogate "
                       f"steps; none certified within {REFINE_MAX_DISPLACEMENT:g} of its raw "
                       f"sample ({far} stopped at that bound)")
        return None, candidates, moved
    best = int(np.argmin(np.where(ok, result.displacement, np.inf)))
    return Found(Trajectory(result.points[best], dt=job.dt), "refined", 0,
                  ("refine:box-clamp",), displacement=float(result.displacement[best])), \
        candidates, moved


def _result(job: Job, found: Found, instruction: str | None, task: str | None,
            formula_source: str, counts: dict[str, int],
            timings: dict[str, float]) -> Generation:
    cert = Certificate.issue(found.trajectory, job.formula, job.ws, vmax=job.vmax,
                             amax=job.amax, dt=job.dt, semantics=job.semantics,
                             solver_statuses=found.statuses, rounds=found.rounds)
    if not cert.ok:  # the monitor is the judge: never hand out an uncertified trajectory
        raise InfeasibleError(f"internal check failed for the {found.source} trajectory",
                              [f"verdict {cert.verdict}, bounds_ok={cert.bounds_ok}"])
    return Generation(formula=job.formula, trajectory=found.trajectory, source=found.source,
                      certificate=cert, counts=counts, timings=timings,
                      instruction=instruction, task=task, formula_source=formula_source,
                      workspace=job.ws, blend_weight=found.blend_weight,
                      displacement=found.displacement)
