"""Verified generation on held-out test episodes: which formula, which source, how realistic.

The test episodes of a trained run (``--model RUN``, a ``gan`` or ``staged`` run folder; its own
dataset is rebuilt from its config, so the split is the run's: new layouts, speakers and
phrasings) each go through ``ltlkit.generate``: the episode's instruction, in the episode's own
layout (``sample.workspace``), from its demonstration's start point. Bounds: vmax = 0.8,
amax = 6.0 per axis, dt = 0.1 (finite semantics; the README kitchen table's), 16 samples.

Per episode: the formula's origin (the instruction→LTL decoder with ``--ltl RUN``, else the
zero-shot template classifier) and whether it is the episode's gold formula (Spot equivalence
under finite semantics, ``Formula.equivalent``); the certified trajectory's source
(``generator`` / ``refined`` / ``repaired`` / ``blended`` / ``planner``, with the blend weight);
its ADE to the episode's demonstration (mean distance over the 50 steps, normalized units) and
the discriminator's probability that it is real (gan runs); the raw samples' satisfaction of
the certified formula (as drawn, after smoothing, after refinement); the seconds per call.
Then per-source counts and realism, the shares the issue's targets name, and the time per
certified trajectory. Every certificate is re-verified independently. ``--refine-steps 0``
turns the guided refinement off (the comparison: same model, same episodes). Last line: JSON.

    python benchmarks/generate.py --model RUN [--ltl RUN] [--episodes N] [--samples 16]
                                  [--refine-steps 40] [--vmax 0.8] [--amax 6.0] [--dt 0.1]
                                  [--split val|test] [--session] [--no-gesture]

``--session`` gives each call ``session=`` its session's earlier utterances, gestures and
layouts (the episodes come in sessions, in order), so the formula is read in context.
``--split val`` runs the validation episodes instead (the split for choices: refinement's
settings were chosen there); the test split is for the one run at the end.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections import Counter, defaultdict

import numpy as np

from ltlkit.errors import FormulaError, GroundingError, InfeasibleError
from ltlkit.generation import REFINE_MAX_DISPLACEMENT, SOURCES, generate

VMAX, AMAX, DT = 0.8, 6.0, 0.1  # the README kitchen table's bounds


def _episodes(run: str, n: int | None, split: str = "test") -> list:
    from ltlkit.neural.training.experiment import read_run
    from ltlkit.neural.training.run_data import build_data

    cfg, _ = read_run(run)
    chosen = build_data(cfg, progress=False).samples[split]
    chosen = [s for s in chosen if s.trajectory is not None]
    return chosen[:n] if n else chosen


def _warm_up(episodes: list, bundle: object, vmax: float, amax: float, dt: float) -> None:
    """One call outside the clock per formula path (the embedder, torch, Spot; and for a layout
    without the kitchen's vocabulary the translate pipeline, whose first call imports
    sentence-transformers, about 4 s): one-time costs a long-running process pays once."""
    from ltlkit._instruction import kitchen_vocabulary  # the rule generate routes by

    other = next((e for e in episodes if not kitchen_vocabulary(e.workspace)), None)
    for ep in [episodes[0]] + ([other] if other is not None else []):
        try:
            generate(ep.instruction, workspace=ep.workspace, n_samples=2, model=bundle,
                     vmax=vmax, amax=amax, dt=dt)
        except (InfeasibleError, FormulaError, GroundingError):
            pass  # warmed all the same


def run(model: str, ltl: str | None = None, n_episodes: int | None = None,
        samples: int = 16, refine_steps: int = 40, vmax: float = VMAX, amax: float = AMAX,
        dt: float = DT, split: str = "test", gesture: bool = True,
        session: bool = False) -> dict:
    from ltlkit.neural.bundle import ModelBundle, shared_embedder
    from ltlkit.neural.data.preprocess import fit_trajectory

    opened = ModelBundle.open(model)
    assert opened is not None
    translator = ModelBundle.open(ltl).translator if ltl else None  # type: ignore[union-attr]
    bundle = ModelBundle(opened.generator, translator)
    episodes = _episodes(model, n_episodes, split)
    contexts = _contexts(episodes) if session else [None] * len(episodes)
    print(f"models: {bundle}; {len(episodes)} {split} episodes; load average "
          f"{os.getloadavg()[0]:.2f}")
    sources: Counter[str] = Counter()
    ade: dict[str, list[float]] = defaultdict(list)
    disc: dict[str, list[float]] = defaultdict(list)
    weights, seconds = [], []
    raw = smoothed = refined = drawn = certified = correct = 0
    with_samples = neural_with_samples = 0  # episodes where the generator drew samples
    moved: list[float] = []  # refined results' displacement from their raw samples
    _warm_up(episodes, bundle, vmax, amax, dt)
    t_all = time.perf_counter()
    print(f"{'task':<20} {'gold?':>5} {'source':<10} {'w':>4} {'ADE':>6} {'D':>5} "
          f"{'raw':>6} {'smooth':>6} {'refined':>7} {'s':>5}")
    for ep, context in zip(episodes, contexts, strict=True):
        demo = fit_trajectory(np.asarray(ep.trajectory.points)[:, :2], 50)[0]  # (50, 2)
        t0 = time.perf_counter()
        try:
            g = generate(ep.instruction, workspace=ep.workspace, start=demo[0],
                         n_samples=samples, vmax=vmax, amax=amax, dt=dt, model=bundle,
                         refine_steps=refine_steps, gesture=ep.gesture if gesture else None,
                         session=context)
        except (InfeasibleError, FormulaError, GroundingError) as exc:
            # no trajectory, a formula naming a proposition this layout lacks, or (a layout
            # without the kitchen's vocabulary) an instruction translate cannot ground
            sources["none"] += 1
            print(f"{ep.task:<20} none: {str(exc).splitlines()[0]}")
            continue
        seconds.append(time.perf_counter() - t0)
        is_gold = g.formula.equivalent(ep.formula, semantics="finite")
        correct += is_gold
        sources[g.source] += 1
        certified += not g.certificate.verify(g.trajectory, ep.workspace) and g.certificate.ok
        pts = np.asarray(g.trajectory.points)
        a = float(np.linalg.norm(pts - demo, axis=-1).mean()) if pts.shape == demo.shape \
            else float("nan")
        ade[g.source].append(a)
        speech = shared_embedder().encode([ep.instruction])[0]
        d = bundle.generator.discriminator_score(g.task or ep.task, speech, pts[None]) \
            if g.task and pts.shape == demo.shape else None
        if d is not None:
            disc[g.source].append(float(d[0]))
        if g.blend_weight is not None:
            weights.append(g.blend_weight)
        n = g.counts
        raw, smoothed = raw + n["satisfied_raw"], smoothed + n["satisfied_smoothed"]
        refined += n.get("satisfied_refined", 0)
        drawn += n["samples"]
        with_samples += n["samples"] > 0
        neural_with_samples += n["samples"] > 0 and g.source in ("generator", "refined")
        if g.displacement is not None and g.source == "refined":
            moved.append(g.displacement)
        w = "-" if g.blend_weight is None else f"{g.blend_weight:.1f}"
        print(f"{ep.task:<20} {'yes' if is_gold else 'NO':>5} {g.source:<10} {w:>4} {a:6.3f} "
              f"{'-' if d is None else f'{d[0]:.2f}':>5} {n['satisfied_raw']:>3}/{n['samples']:<2} "
              f"{n['satisfied_smoothed']:>3}/{n['samples']:<2} "
              f"{n.get('satisfied_refined', 0):>4}/{n.get('refined', 0):<2} {seconds[-1]:5.2f}")
    total = time.perf_counter() - t_all
    n_ep = len(episodes)
    neural = sources["generator"] + sources["refined"]
    print(f"bounds: vmax {vmax:g}, amax {amax:g} (per axis), dt {dt:g}; {samples} samples, "
          f"{refine_steps} refinement steps; load average {os.getloadavg()[0]:.2f}")
    for s in (*SOURCES, "none"):
        if sources[s]:
            d_text = f", D {statistics.mean(disc[s]):.2f}" if disc[s] else ""
            print(f"  {s:<10} {sources[s]:>4} ({100 * sources[s] / n_ep:5.1f}%)  ADE "
                  f"{np.nanmean(ade[s]) if ade[s] else float('nan'):.3f}{d_text}")
    print(f"raw samples satisfying the certified formula: {raw}/{drawn} = "
          f"{100 * raw / max(drawn, 1):.1f}% (after smoothing {100 * smoothed / max(drawn, 1):.1f}%"
          f"; refined ones verified {refined})")
    print(f"certified outputs from generator or refined: {neural}/{n_ep} = "
          f"{100 * neural / n_ep:.1f}%; certified: {certified}/{n_ep}; formula correct: "
          f"{correct}/{n_ep} = {100 * correct / n_ep:.1f}%")
    print(f"  of the certified: {neural}/{certified} = {100 * neural / max(certified, 1):.1f}%; "
          f"of the episodes where the generator drew samples (a task template; none for a "
          f"translated formula): {neural_with_samples}/{with_samples} = "
          f"{100 * neural_with_samples / max(with_samples, 1):.1f}%")
    if moved:
        print(f"refined displacement from the raw sample: median {statistics.median(moved):.3f},"
              f" max {max(moved):.3f} (bound {REFINE_MAX_DISPLACEMENT:g})")
    per = total / max(certified, 1)
    print(f"seconds per certified trajectory: {per:.3f} (median call "
          f"{statistics.median(seconds) if seconds else float('nan'):.3f})")
    return {"benchmark": "generate", "model": str(model), "split": split, "episodes": n_ep,
            "samples": samples, "refine_steps": refine_steps, "gesture": gesture,
            "session": session,
            "vmax": vmax, "amax": amax, "dt": dt, "sources": dict(sources),
            "raw_satisfied_pct": round(100 * raw / max(drawn, 1), 1),
            "smoothed_satisfied_pct": round(100 * smoothed / max(drawn, 1), 1),
            "neural_source_pct": round(100 * neural / n_ep, 1),
            "certified_pct": round(100 * certified / n_ep, 1),
            "neural_of_certified_pct": round(100 * neural / max(certified, 1), 1),
            "neural_with_samples": [neural_with_samples, with_samples],
            "refined_displacement_max": round(max(moved), 4) if moved else None,
            "formula_correct_pct": round(100 * correct / n_ep, 1),
            "ade_by_source": {k: round(float(np.nanmean(v)), 4) for k, v in ade.items()
                              if np.isfinite(v).any()},
            "disc_by_source": {k: round(statistics.mean(v), 3) for k, v in disc.items() if v},
            "blend_weights": sorted(weights),
            "seconds_per_certified": round(per, 3),
            "load_average": round(os.getloadavg()[0], 2)}


def _contexts(episodes: list) -> list:
    """One ``SessionContext`` per episode: its session's earlier utterances, gestures and
    layouts, in order (the kitchen dataset's sessions begin at a random task, so
    ``session_start="anywhere"``)."""
    from ltlkit.neural.intent import SessionContext

    earlier: dict[str, list] = defaultdict(list)  # each session's episodes so far
    out = []
    for ep in episodes:
        before = earlier[ep.session]
        out.append(SessionContext(participant=ep.participant,
                                  previous_texts=tuple(e.instruction for e in before),
                                  previous_gestures=tuple(e.gesture for e in before),
                                  previous_workspaces=tuple(e.workspace for e in before),
                                  session_start="anywhere"))
        before.append(ep)
    return out


def _session_formulas(episodes: list, bundle: object) -> list:
    """The session row of ``--formula-only``: ``generate``'s instruction path with
    ``session=`` each episode's :func:`_contexts`. A formula naming a proposition the layout
    lacks is None."""
    from ltlkit._instruction import formula_for

    out: list = []
    for ep, session in zip(episodes, _contexts(episodes), strict=True):
        try:
            out.append(formula_for(ep.instruction, None, bundle, ep.workspace, session,
                                    gesture=ep.gesture)[0])
        except FormulaError:
            out.append(None)
    return out


def formulas(model: str, ltl: str | None = None, n_episodes: int | None = None,
             split: str = "test") -> dict:
    """``--formula-only``: the instruction path alone (``generate``'s own routing,
    ``formula_for``) on every episode of the split, from the text alone and from the text
    with the episode's gesture: formula correct (Spot equivalence with the gold formula), per
    kind of reference ("" names its object; "deictic" points; "scene" says "the other")."""
    from ltlkit._instruction import formula_for
    from ltlkit.neural.bundle import ModelBundle

    opened = ModelBundle.open(ltl) if ltl else None
    bundle = ModelBundle(None, opened.translator) if opened is not None else None
    episodes = _episodes(model, n_episodes, split)
    kinds = sorted({ep.referential for ep in episodes})
    out: dict = {"benchmark": "generate-formulas", "model": str(model), "split": split,
                 "episodes": len(episodes), "by_kind_n": {k: sum(ep.referential == k
                                                             for ep in episodes) for k in kinds}}
    t0 = time.perf_counter()
    for mode in ("text", "text+gesture", "text+gesture+session"):
        hit: Counter[str] = Counter()
        specs = _session_formulas(episodes, bundle) if mode.endswith("session") else None
        for i, ep in enumerate(episodes):
            g = ep.gesture if mode != "text" else None
            try:
                spec = specs[i] if specs is not None else formula_for(
                    ep.instruction, None, bundle, ep.workspace, gesture=g)[0]
            except FormulaError:
                spec = None
            if spec is not None:  # None: a proposition the layout lacks, not the gold one
                hit[ep.referential] += spec.equivalent(ep.formula, semantics="finite")
        total = sum(hit.values())
        out[mode] = {"formula_correct_pct": round(100 * total / len(episodes), 1),
                     "by_kind_pct": {k: round(100 * hit[k] / out["by_kind_n"][k], 1)
                                     for k in kinds}}
        shown = ", ".join(f"{k or 'named'} {hit[k]}/{out['by_kind_n'][k]}" for k in kinds)
        print(f"{mode:<21} formula correct {total}/{len(episodes)} = "
              f"{100 * total / len(episodes):.1f}% ({shown})")
    out["seconds"] = round(time.perf_counter() - t0, 1)
    out["load_average"] = round(os.getloadavg()[0], 2)
    return out


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", required=True, help="a trained gan or staged run folder")
    p.add_argument("--ltl", default=None, help="a trained ltl run folder (default: zero-shot)")
    p.add_argument("--episodes", type=int, default=None, help="only the first N test episodes")
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--refine-steps", type=int, default=40)
    p.add_argument("--vmax", type=float, default=VMAX)
    p.add_argument("--amax", type=float, default=AMAX)
    p.add_argument("--dt", type=float, default=DT)
    p.add_argument("--split", choices=("val", "test"), default="test",
                   help="val for choices (tuning), test once at the end (default)")
    p.add_argument("--no-gesture", action="store_true",
                   help="classify from the text alone (the comparison row)")
    p.add_argument("--session", action="store_true",
                   help="each instruction read after its session's earlier ones "
                   "(generate(session=...)), as the --formula-only session row")
    p.add_argument("--formula-only", action="store_true",
                   help="only the instruction path, every episode of the split, text alone "
                   "and text with gesture")
    a = p.parse_args()
    if a.formula_only:
        print(json.dumps(formulas(a.model, a.ltl, a.episodes, a.split)))
    else:
        print(json.dumps(run(a.model, a.ltl, a.episodes, a.samples, a.refine_steps, a.vmax,
                             a.amax, a.dt, a.split, not a.no_gesture, a.session)))
