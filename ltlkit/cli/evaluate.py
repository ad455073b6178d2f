"""``ltlkit evaluate RUN...``: the kitchen benchmark and the per-run tables of trained runs.

The benchmark table puts the learned pathways (``staged``, ``gan``: ADE/FDE on the predicted
steps after the observed history, the generator's best-of-K stated as such, the shares
satisfying their formula in the episode's own layout before and after smoothing, bound
violations), their ablations (``ablation:no-vision``, ``-gesture``, ``-speech``, ``-history``:
one modality removed at test time), the baselines (``baseline:cv``, ``baseline:straight``,
``baseline:nearest``) and the planner given the gold formula (``reference:planner``) on the
same test episodes, scored once at the end of each run; instruction → LTL runs add their
accuracy on referential utterances, speech only vs with gesture and scene. Below it, the
per-run tables (like the paper's Table 5) and, when NatSGLD is found (``--natsgld ROOT``, or
``../shared/natsgld``), the accuracy of ltl runs on the real utterances per participant next to
the zero-shot template classifier.

Translator runs (``ltlkit train translator``) get their own table
(:func:`ltlkit.neural.translation.evaluate.translator_rows`): Spot equivalence on the held-out
Lang2LTL utterances (with and without the formula ranker), an environment whose names never
occur in training, the kitchen's held-out phrasings and the real NatSGLD speech, or, for a run
split by pattern type, on the pattern types it never saw.

``--json`` prints ``{"rows": [...], "ltl_rows": [...], "runs": [...], "natsgld": [...],
"translator": {RUN: {ROW: {...}}}}``; every row of ``rows`` has ``name``, ``ade``, ``fde``,
``split`` and the table's other columns.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from ltlkit.errors import ConfigError

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    p = sub.add_parser("evaluate", help="the kitchen benchmark of trained runs",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", metavar="RUN", help="run folders of `ltlkit train`")
    p.add_argument("--natsgld", default=None, metavar="ROOT",
                   help="NatSGLD folder for the real-utterance evaluation of ltl runs")
    p.add_argument("--no-natsgld", action="store_true", help="skip the NatSGLD evaluation")
    p.add_argument("--json", action="store_true", help="print rows as JSON")
    p.add_argument("--kitchen", type=int, default=300, metavar="N",
                   help="translator runs: kitchen held-out phrasings scored (default 300)")
    p.set_defaults(func=run)


def _natsgld_root(arg: str | None) -> Path | None:
    if arg is not None:
        return Path(arg)
    for base in (Path.cwd().parent, Path(__file__).resolve().parents[2].parent):
        candidate = base / "shared" / "natsgld"
        if candidate.is_dir():
            return candidate
    return None


def _is_translator(run: str) -> bool:
    """Whether ``run/config.json`` says a translator run (anything unreadable: not one; the
    other path reports it)."""
    try:
        doc = json.loads((Path(run) / "config.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and doc.get("kind") == "translator"


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch: no spinning threads
    if args.kitchen < 0:
        raise ConfigError(f"--kitchen must be >= 0, got {args.kitchen}")
    translators = [r for r in args.runs if _is_translator(r)]
    others = [r for r in args.runs if r not in translators]
    root = None if args.no_natsgld else _natsgld_root(args.natsgld)
    tables: dict[str, Any] = {}
    if translators:
        from ltlkit.neural.translation.evaluate import translator_rows

        for r in translators:
            tables[r] = translator_rows(r, natsgld=root, kitchen=args.kitchen)
    if not others:
        if args.json:
            print(json.dumps({"rows": [], "ltl_rows": [], "runs": [], "natsgld": [],
                              "translator": tables}, indent=2, sort_keys=True, default=str))
        else:
            _print_translators(tables)
        return 0
    from ltlkit.neural.reports import (
        benchmark_rows,
        compare_runs,
        format_benchmark,
        format_natsgld,
        format_tables,
        natsgld_ltl_eval,
    )

    rows = compare_runs(others)
    bench = benchmark_rows(rows)
    natsgld = []
    if root is not None:
        for row in rows:
            if row.get("kind") == "ltl":
                natsgld.append(natsgld_ltl_eval(row["path"], root))
    if args.json:
        runs = [{k: v for k, v in r.items() if k != "benchmark"} for r in rows]
        print(json.dumps({"rows": bench["rows"], "ltl_rows": bench["ltl"], "runs": runs,
                          "natsgld": natsgld, "translator": tables}, indent=2, sort_keys=True,
                         default=str))
        return 0
    if bench["rows"] or bench["ltl"]:
        print(format_benchmark(bench))
        print()
    print(format_tables(rows))
    for result in natsgld:
        print()
        print(format_natsgld(result))
    if tables:
        print()
        _print_translators(tables)
    return 0


def _print_translators(tables: dict[str, Any]) -> None:
    from ltlkit.neural.translation.evaluate import format_rows

    for i, (name, rows) in enumerate(tables.items()):
        if i:
            print()
        print(f"translator run {name}")
        print(format_rows(rows))
