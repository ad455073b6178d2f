"""Comparing trained runs: the Table-5-style summary and the NatSGLD utterance evaluation.

:func:`compare_runs` reads each run's ``test.json`` into rows; :func:`format_tables` renders the
trajectory table (ADE/FDE with the convention stated, plus the formula-satisfaction and
bound-violation shares the paper lacks) and the instruction → LTL table.
:func:`natsgld_ltl_eval` translates the real NatSGLD utterances with an ``ltl`` run and scores
them per participant next to the zero-shot template classifier.
"""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ltlkit import _io
from ltlkit.errors import CheckpointError

__all__ = [
    "BENCH_COLUMNS",
    "LTL_COLUMNS",
    "PAPER",
    "TRAJ_COLUMNS",
    "benchmark_rows",
    "check_targets",
    "compare_runs",
    "format_benchmark",
    "format_natsgld",
    "format_tables",
    "format_targets",
    "natsgld_ltl_eval",
]

PATHWAY = {"staged": "staged LTL→traj", "gan": "direct (GAN)", "ltl": "instruction→LTL"}
# (header, test.json key, format); shares are printed as percentages
TRAJ_COLUMNS = (("ADE", "ade", ".4f"), ("FDE", "fde", ".4f"), ("ADE@K", "ade_best", ".4f"),
                ("FDE@K", "fde_best", ".4f"), ("K", "n_samples", "d"),
                ("sat%", "sat_before", "%"), ("sat% smoothed", "sat_after", "%"),
                ("bound viol%", "bounds_before", "viol"),
                ("bound viol% smoothed", "bounds_after", "viol"),
                ("ok% smoothed", "ok_after", "%"), ("epochs", "epochs", "d"),
                ("train s", "train_time_s", ".0f"))
LTL_COLUMNS = (("exact", "exact_match", "%"), ("prefix", "prefix_accuracy", "%"),
               ("balance", "paren_balance", "%"), ("valid", "validity", "%"),
               ("semantic", "semantic_accuracy", "%"),
               ("semantic held-out", "semantic_accuracy_heldout", "%"),
               ("all held-out phrasings", "semantic_accuracy_suite", "%"),
               ("parse fail", "parse_failures", ".0f"), ("epochs", "epochs", "d"),
               ("train s", "train_time_s", ".0f"))


def compare_runs(runs: Sequence[str | Path]) -> list[dict[str, Any]]:
    """One row per run folder: its name, kind and ``test.json`` content."""
    rows = []
    for run in map(Path, runs):
        try:
            test = _io.loads_json((run / "test.json").read_text(), CheckpointError)
        except FileNotFoundError:
            raise CheckpointError(f"{run}: no test.json (is it a finished ltlkit train run?)") \
                from None
        except CheckpointError as exc:
            raise CheckpointError(f"{run}/test.json: malformed ({exc})") from None
        rows.append({"run": run.name or str(run), "path": str(run), **test})
    return rows


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return "-"
    if fmt == "%":
        return f"{100 * float(value):.1f}"
    if fmt == "viol":
        return f"{100 * (1 - float(value)):.1f}"
    if fmt == "d":
        return str(int(value))
    return format(float(value), fmt)


def _render(head: list[str], body: list[list[str]]) -> str:
    """Columns padded to their widest cell; the first two left-aligned, numbers right."""
    widths = [max(len(x) for x in col) for col in zip(head, *body, strict=True)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(x.rjust(w) if i > 1 else x.ljust(w)
                        for i, (x, w) in enumerate(zip(line, widths, strict=True)))
              for line in body]
    return "\n".join(lines)


def _table(rows: list[dict[str, Any]], columns: Sequence[tuple[str, str, str]]) -> str:
    head = ["run", "pathway"] + [c[0] for c in columns]
    body = [[str(r["run"]), PATHWAY.get(r.get("kind", ""), "?")]
            + [_cell(r.get(key), fmt) for _, key, fmt in columns] for r in rows]
    return _render(head, body)


def format_tables(rows: list[dict[str, Any]]) -> str:
    """The trajectory table and the instruction → LTL table (each only if it has rows)."""
    parts = []
    traj = [r for r in rows if r.get("kind") in ("staged", "gan")]
    if traj:
        bounds = traj[0].get("bounds", {})
        parts.append("Trajectory generation (kitchen held-out split, normalized coordinates)\n"
                     + _table(traj, TRAJ_COLUMNS)
                     + "\nADE/FDE: mean over steps, samples and conditions; ADE@K/FDE@K: "
                       "best of K samples per condition. sat%: trajectories satisfying their "
                       "formula (finite semantics); bound viol%: exceeding "
                       f"vmax={bounds.get('vmax')}, amax={bounds.get('amax')} (per axis, "
                       f"dt={bounds.get('dt')}); smoothed: after the OSQP projection.")
    ltl = [r for r in rows if r.get("kind") == "ltl"]
    if ltl:
        parts.append("Instruction → LTL (kitchen held-out speakers; shares in %)\n"
                     + _table(ltl, LTL_COLUMNS)
                     + "\nsemantic: Spot language equivalence with the reference, parse "
                       "failures counted as wrong; held-out: test utterances using held-out "
                       "phrasings; all held-out phrasings: every held-out phrasing of every "
                       "task, each said by two unseen speakers.")
    return "\n\n".join(parts)


def natsgld_ltl_eval(run: str | Path, root: str | Path, *, embedder: Any = None
                     ) -> dict[str, Any]:
    """Semantic accuracy per participant on real NatSGLD utterances: model vs zero-shot."""
    from ltlkit.neural.data.natsgld import load_natsgld
    from ltlkit.neural.evaluation.metrics import semantic_accuracy, validity
    from ltlkit.neural.intent import IntentClassifier
    from ltlkit.neural.pretrained import load_ltl_model

    samples, report = load_natsgld(root)
    translator = load_ltl_model(run, embedder=embedder)
    predicted = translator.translate_samples(samples)
    zero_shot = [i.formula for i in IntentClassifier(translator.embedder).predict(
        [s.instruction for s in samples])]
    groups: dict[str, list[int]] = defaultdict(list)
    for i, s in enumerate(samples):
        groups[s.participant].append(i)
    per = {}
    for pid, idx in sorted(groups.items()):
        ref = [samples[i].formula for i in idx]
        per[pid] = {"n": len(idx),
                    "model": semantic_accuracy([predicted[i] for i in idx], ref)[
                        "semantic_accuracy"],
                    "zero_shot": semantic_accuracy([zero_shot[i] for i in idx], ref)[
                        "semantic_accuracy"]}
    ref = [s.formula for s in samples]
    return {"run": str(run), "root": str(root), "n": len(samples),
            "rejected": len(getattr(report, "rejected", ())),
            "validity": validity(predicted),
            "model": semantic_accuracy(predicted, ref)["semantic_accuracy"],
            "zero_shot": semantic_accuracy(zero_shot, ref)["semantic_accuracy"],
            "per_participant": per}


def format_natsgld(result: dict[str, Any]) -> str:
    """The per-participant NatSGLD table of :func:`natsgld_ltl_eval`."""
    lines = [(f"NatSGLD utterances ({result['n']} aligned to a task, {result['root']}): "
              f"semantic accuracy of {Path(result['run']).name} vs the zero-shot template "
              "classifier"),
             "participant     n   model%  zero-shot%"]
    for pid, r in result["per_participant"].items():
        lines.append(f"P{pid:<10s} {r['n']:5d}  {100 * r['model']:6.1f}  "
                     f"{100 * r['zero_shot']:9.1f}")
    lines.append(f"{'all':11s} {result['n']:5d}  {100 * result['model']:6.1f}  "
                 f"{100 * result['zero_shot']:9.1f}   (model validity "
                 f"{100 * result['validity']:.1f}%)")
    return "\n".join(lines)


# -- the kitchen benchmark (rows written by the runs' final tests) ------------------------------

# the paper's figures (ADE, FDE; NatSGLD, its own protocol): what the targets compare against
PAPER = {"staged": (0.040, 0.036), "gan": (0.021, 0.018)}
# (header, row key, format)
BENCH_COLUMNS = (("ADE", "ade", ".4f"), ("FDE", "fde", ".4f"), ("ADE@K", "ade_best", ".4f"),
                 ("FDE@K", "fde_best", ".4f"), ("K", "k", "d"),
                 ("ADE ref", "ade_referential", ".4f"), ("FDE ref", "fde_referential", ".4f"),
                 ("sat%", "sat", "%"), ("sat% smoothed", "sat_smoothed", "%"),
                 ("viol%", "bounds_violated", "%"),
                 ("viol% smoothed", "bounds_violated_smoothed", "%"))
_LTL_BENCH = (("semantic", "semantic", "%"), ("referential", "semantic_referential", "%"),
              ("n ref", "n_referential", "d"), ("valid", "validity", "%"))


def benchmark_rows(runs: list[dict[str, Any]]) -> dict[str, list[Any]]:
    """``{"rows": trajectory rows, "ltl": instruction → LTL rows, "missing": runs without a
    benchmark}`` from :func:`compare_runs` rows. Model and ablation rows come from every run
    (with its ``run`` name); baseline and reference rows once per set of test episodes."""
    traj: list[dict[str, Any]] = []
    ltl: list[dict[str, Any]] = []
    missing: list[str] = []
    seen: set[tuple[str, str]] = set()
    for run in runs:
        bench = run.get("benchmark")
        if not isinstance(bench, dict) or not isinstance(bench.get("rows"), list):
            missing.append(run["run"])
            continue
        episodes = str(bench.get("episodes", ""))
        for row in bench["rows"]:
            row = {**row, "episodes": episodes}
            if row.get("pathway") == "ltl":
                ltl.append({**row, "run": run["run"]})
            elif row.get("pathway") in ("staged", "gan"):
                traj.append({**row, "run": run["run"]})
            elif (episodes, row["name"]) not in seen:
                seen.add((episodes, row["name"]))
                traj.append({**row, "run": None})
    order = {"staged": 0, "gan": 1, "ablation": 2, "baseline": 3, "reference": 4}
    traj.sort(key=lambda r: (order.get(str(r["name"]).split(":")[0], 5),
                             order.get(str(r.get("pathway")), 5)))
    return {"rows": traj, "ltl": ltl, "missing": missing}


def _bench_table(rows: list[dict[str, Any]], columns: Sequence[tuple[str, str, str]],
                 label: str) -> str:
    head = ["row", label] + [c[0] for c in columns]
    body = [[str(r["name"]), str(r.get(label) or "-")]
            + [_cell(r.get(key), fmt) for _, key, fmt in columns] for r in rows]
    return _render(head, body)


def format_benchmark(bench: dict[str, list[Any]]) -> str:
    """The benchmark table (and the instruction → LTL one) of :func:`benchmark_rows`."""
    parts = []
    rows = bench["rows"]
    if rows:
        sets = sorted({str(r.get("episodes")) for r in rows})
        n = rows[0].get("n")
        title = (f"Kitchen benchmark: {n} held-out test episodes (own layouts, speakers, "
                 "phrasings), predicted steps t >= H only, normalized coordinates")
        if len(sets) > 1:
            title += (f"\nWARNING: the runs were tested on {len(sets)} different sets of "
                      "episodes; compare rows of one set only (see --json 'episodes')")
        parts.append(title + "\n" + _bench_table(rows, BENCH_COLUMNS, "pathway") + "\n"
                     "ADE/FDE: mean over steps, samples and episodes; ADE@K/FDE@K: best of K "
                     "samples per episode (the generator; staged and baselines are "
                     "deterministic, K = 1; ablations of the generator: mean only). ref: "
                     "episodes with a referential instruction. sat%: whole trajectories "
                     "satisfying their gold formula in the episode's own layout; viol%: "
                     "exceeding the velocity/acceleration bounds; smoothed: after the "
                     "spec-free OSQP projection. Baseline choices made on val; "
                     "reference:planner is the planner given the gold formula, not a model.")
    if bench["ltl"]:
        parts.append("Instruction → LTL on the same test split (semantic accuracy, %; "
                     "referential: instructions only gesture or scene resolve)\n"
                     + _bench_table(bench["ltl"], _LTL_BENCH, "run")
                     + "\nspeech-only: gesture and scene removed at test time; :greedy: "
                       "without the template re-ranking.")
    if bench["missing"]:
        parts.append("No benchmark rows in " + ", ".join(bench["missing"])
                     + " (tested by an older ltlkit: retrain it, or recompute its test with "
                       "ltlkit.neural.retest_run).")
    return "\n\n".join(parts)


def _find(rows: list[dict[str, Any]], name: str, pathway: str | None = None
          ) -> dict[str, Any] | None:
    return next((r for r in rows if r["name"] == name
                 and (pathway is None or r.get("pathway") == pathway)), None)


def check_targets(bench: dict[str, list[Any]], runs: Sequence[dict[str, Any]] = (),
                  *, margin: float = 0.30, hurt: float = 0.05, budget_s: float = 600.0
                  ) -> list[dict[str, Any]]:
    """The kitchen benchmark's targets, each ``{"target", "met" (bool or None when it cannot
    be judged), "detail"}``: both pathways beat constant velocity and nearest by >= ``margin``
    ADE; the generator's best-of-K beats the staged decoder; removing vision or gesture raises
    the referential ADE by >= ``hurt`` (and lowers LTL accuracy on referential utterances);
    the distance to the paper's figures; each training run within ``budget_s``."""
    rows, out = bench["rows"], []

    def add(target: str, met: bool | None, detail: str) -> None:
        out.append({"target": target, "met": met, "detail": detail})

    cv, nn = _find(rows, "baseline:cv"), _find(rows, "baseline:nearest")
    for kind in ("staged", "gan"):
        model = _find(rows, kind, kind)
        if model is None or cv is None or nn is None:
            add(f"{kind} beats CV and nearest by >= {margin:.0%} ADE", None, "rows missing")
            continue
        gains = {b["name"]: 1 - model["ade"] / b["ade"] for b in (cv, nn)}
        add(f"{kind} beats CV and nearest by >= {margin:.0%} ADE",
            all(g >= margin for g in gains.values()),
            ", ".join(f"{n}: {g:+.0%}" for n, g in gains.items())
            + f" (mean ADE {model['ade']:.4f})")
    gan, staged = _find(rows, "gan", "gan"), _find(rows, "staged", "staged")
    if gan is not None and staged is not None:
        add(f"generator best-of-{gan['k']} beats staged", gan["ade_best"] < staged["ade"],
            f"ADE@{gan['k']} {gan['ade_best']:.4f} vs staged {staged['ade']:.4f}")
    else:
        add("generator best-of-K beats staged", None, "needs a gan and a staged run")
    for kind in ("staged", "gan"):
        model = _find(rows, kind, kind)
        for name in ("ablation:no-vision", "ablation:no-gesture"):
            abl = _find(rows, name, kind)
            target = f"{name} hurts {kind} on referential"
            if model is None or abl is None or not model.get("ade_referential"):
                add(target, None, "rows or referential episodes missing")
                continue
            rise = abl["ade_referential"] / model["ade_referential"] - 1
            add(target, rise >= hurt, f"referential ADE {model['ade_referential']:.4f} -> "
                f"{abl['ade_referential']:.4f} ({rise:+.1%}; needs >= {hurt:+.0%})")
    full, speech = _find(bench["ltl"], "ltl"), _find(bench["ltl"], "ltl:speech-only")
    if full is not None and speech is not None and full.get("semantic_referential") is not None:
        add("instruction→LTL: gesture and scene help on referential",
            full["semantic_referential"] > speech["semantic_referential"],
            f"{100 * speech['semantic_referential']:.1f}% speech-only -> "
            f"{100 * full['semantic_referential']:.1f}% with gesture and scene "
            f"(n = {full['n_referential']})")
    for kind, (p_ade, p_fde) in PAPER.items():
        model = _find(rows, kind, kind)
        if model is None:
            continue
        ade_key = "ade_best" if kind == "gan" else "ade"
        fde_key = "fde_best" if kind == "gan" else "fde"
        add(f"{kind} reaches the paper's {p_ade:.3f}/{p_fde:.3f}",
            model[ade_key] <= p_ade and model[fde_key] <= p_fde,
            f"{ade_key} {model[ade_key]:.4f} ({model[ade_key] / p_ade:.1f}x), {fde_key} "
            f"{model[fde_key]:.4f} ({model[fde_key] / p_fde:.1f}x); the paper's protocol "
            "has neither held-out layouts nor an observed history")
    for run in runs:
        if run.get("train_time_s") is not None:
            add(f"{run['run']} trains within {budget_s / 60:.0f} min",
                float(run["train_time_s"]) <= budget_s,
                f"{float(run['train_time_s']):.0f} s over {run.get('epochs')} epochs")
    return out


def format_targets(targets: list[dict[str, Any]]) -> str:
    """One line per target: MET, MISSED or ? (cannot be judged), and the figures."""
    mark = {True: "MET   ", False: "MISSED", None: "?     "}
    return "\n".join(f"{mark[t['met']]}  {t['target']}: {t['detail']}" for t in targets)
