"""The kitchen benchmark end to end: train the pathways, print one table and the targets.

Builds one kitchen v2 dataset (episodes in their own layouts, split by layout, speaker and
phrasing; the ``TrainConfig`` defaults: 1,500 samples, data seed 0), trains ``staged``, ``gan``
and ``ltl`` on it with their default configs (``--fast``: the demo's quick model settings, 600
samples of 10 speakers), each run scoring the test split once at its end (model, ablations,
baselines chosen on val, the planner reference), then prints the table of ``ltlkit evaluate``
and the issue's targets marked MET or MISSED:

- both learned pathways beat constant velocity and the nearest training episode by >= 30% ADE;
- the generator's best-of-20 beats the staged decoder;
- removing vision or gesture measurably (>= 5%) raises the ADE on referential utterances, and
  speech-only instruction → LTL is less accurate on them;
- the distance to the paper's figures (staged 0.040/0.036, generator 0.021/0.018);
- each training run within 10 minutes on 2 CPU cores.

Last line: JSON (rows, targets, timings).

    python benchmarks/episodes.py [--fast] [--out runs/benchmark] [--kinds staged gan ltl]
                                  [--resume]
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch: no spinning threads

from ltlkit.neural.data.kitchen import DatasetConfig
from ltlkit.neural.models.config import load_run_config
from ltlkit.neural.reports import (
    benchmark_rows,
    check_targets,
    compare_runs,
    format_benchmark,
    format_targets,
)
from ltlkit.neural.training.experiment import FAST_OVERRIDES, run_is_current, train_run
from ltlkit.neural.training.run_data import build_data
from ltlkit.neural.training.trainer import seed_everything

KINDS = ("staged", "gan", "ltl")
# what the runs share (one dataset, so the same test episodes): the data side of train
_DATA_KEYS = ("n_samples", "participants", "batch_size", "data_seed", "val_fraction",
              "test_fraction")
# --fast: the demo's trajectory data size with the demo's ltl speaker count (10: with 8
# speakers the current v2 build cannot redraw some val utterances off the train phrasings)
FAST_DATA = {"n_samples": 600, "participants": 10, "batch_size": 16}


def _overrides(kind: str, fast: bool, epochs: int | None, n_samples: int | None
               ) -> dict[str, dict[str, Any]]:
    model = dict(FAST_OVERRIDES[kind]["model"]) if fast else {}
    train: dict[str, Any] = {"plot": False}
    if fast:  # one dataset for every kind
        train.update(FAST_DATA, epochs=FAST_OVERRIDES[kind]["train"]["epochs"])
    if epochs is not None:
        train["epochs"] = epochs
    if n_samples is not None:
        train["n_samples"] = n_samples
    return {"model": model, "train": train}


def run(out: Path, kinds: tuple[str, ...], *, fast: bool, epochs: int | None,
        n_samples: int | None, resume: bool = False) -> dict[str, Any]:
    cfgs = {k: load_run_config(k, overrides=_overrides(k, fast, epochs, n_samples))
            for k in kinds}
    shared = {(tuple(getattr(c.train, k) for k in _DATA_KEYS)) for c in cfgs.values()}
    if len(shared) != 1:
        raise SystemExit(f"the runs' data settings differ: {shared}")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    t = cfgs[kinds[0]].train
    dataset = DatasetConfig(participants=t.participants, version=2, fractions=(
        1 - t.val_fraction - t.test_fraction, t.val_fraction, t.test_fraction))
    data = build_data(cfgs[kinds[0]], progress=False, dataset=dataset)  # v2: own layouts
    timings["data_s"] = round(time.perf_counter() - t0, 1)
    print(f"data: {data.meta['splits']} in {timings['data_s']:.0f} s", flush=True)
    for kind in kinds:
        if resume and (out / kind / "test.json").is_file() and run_is_current(out / kind):
            print(f"{kind}: finished earlier in {out / kind}, kept", flush=True)
            continue
        t0 = time.perf_counter()
        seed_everything(cfgs[kind].train.seed)
        result = train_run(cfgs[kind], out / kind, progress=False, data=data,
                           resume=resume and (out / kind / "checkpoint.pt").is_file())
        timings[f"{kind}_s"] = round(time.perf_counter() - t0, 1)
        print(f"{kind}: trained {result['epochs']} epochs in {result['train_time_s']:.0f} s, "
              f"run with its final test {timings[f'{kind}_s']:.0f} s", flush=True)
    runs = compare_runs([out / k for k in kinds])
    bench = benchmark_rows(runs)
    targets = check_targets(bench, runs)
    print()
    print(format_benchmark(bench))
    print()
    print("Targets (issue 13; on held-out test layouts, "
          f"{'--fast settings' if fast else 'default configs'}, 2 CPU cores):")
    print(format_targets(targets))
    return {"rows": bench["rows"], "ltl_rows": bench["ltl"], "targets": targets,
            "timings": timings, "fast": fast, "splits": data.meta["splits"]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--fast", action="store_true", help="the demo's quick settings")
    p.add_argument("--out", default="runs/benchmark", help="where the run folders go")
    p.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    p.add_argument("--epochs", type=int, default=None, help="override every run's epochs")
    p.add_argument("--n-samples", type=int, default=None, help="override the dataset size")
    p.add_argument("--resume", action="store_true",
                   help="keep finished runs in --out, continue interrupted ones from their "
                        "checkpoint")
    args = p.parse_args()
    import torch

    torch.set_num_threads(2)
    doc = run(Path(args.out), tuple(args.kinds), fast=args.fast, epochs=args.epochs,
              n_samples=args.n_samples, resume=args.resume)
    print(json.dumps(doc, default=str, sort_keys=True))


if __name__ == "__main__":
    main()
