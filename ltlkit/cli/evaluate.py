"""``ltlkit evaluate RUN...``: compare trained runs in one table (like the paper's Table 5).

Trajectory runs show ADE/FDE (convention stated under the table) and the shares of
trajectories that satisfy their formula and exceed the bounds, before and after smoothing;
instruction → LTL runs show exact match, prefix accuracy, balance, validity and semantic
accuracy, and, when NatSGLD is found (``--natsgld ROOT``, or ``../shared/natsgld``), the
accuracy on the real utterances per participant next to the zero-shot template classifier.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    p = sub.add_parser("evaluate", help="compare trained runs (Table 5 style)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", metavar="RUN", help="run folders of `ltlkit train`")
    p.add_argument("--natsgld", default=None, metavar="ROOT",
                   help="NatSGLD folder for the real-utterance evaluation of ltl runs")
    p.add_argument("--no-natsgld", action="store_true", help="skip the NatSGLD evaluation")
    p.add_argument("--json", action="store_true", help="print rows as JSON")
    p.set_defaults(func=run)


def _natsgld_root(arg: str | None) -> Path | None:
    if arg is not None:
        return Path(arg)
    for base in (Path.cwd().parent, Path(__file__).resolve().parents[2].parent):
        candidate = base / "shared" / "natsgld"
        if candidate.is_dir():
            return candidate
    return None


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch: no spinning threads
    from ltlkit.neural.reports import (
        compare_runs,
        format_natsgld,
        format_tables,
        natsgld_ltl_eval,
    )

    rows = compare_runs(args.runs)
    root = None if args.no_natsgld else _natsgld_root(args.natsgld)
    natsgld = []
    if root is not None:
        for row in rows:
            if row.get("kind") == "ltl":
                natsgld.append(natsgld_ltl_eval(row["path"], root))
    if args.json:
        print(json.dumps({"runs": rows, "natsgld": natsgld}, indent=2, sort_keys=True,
                         default=str))
        return 0
    print(format_tables(rows))
    for result in natsgld:
        print()
        print(format_natsgld(result))
    return 0
