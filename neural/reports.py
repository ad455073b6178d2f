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
    "LTL_COLUMNS",
    "TRAJ_COLUMNS",
    "compare_runs",
    "format_natsgld",
    "format_tables",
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


def _table(rows: list[dict[str, Any]], columns: Sequence[tuple[str, str, str]]) -> str:
    head = ["run", "pathway"] + [c[0] for c in columns]
    body = [[r["run"], PATHWAY.get(r.get("kind", ""), "?")]
            + [_cell(r.get(key), fmt) for _, key, fmt in columns] for r in rows]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body, strict=False)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=False)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(str(x).rjust(w) if i > 1 else str(x).ljust(w)
                        for i, (x, w) in enumerate(zip(line, widths, strict=False)))
              for line in body]
    return "\n".join(lines)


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
