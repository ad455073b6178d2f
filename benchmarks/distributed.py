"""Benchmark: ``ltlkit.check_many`` and ``ltlkit data build`` on the local engine against the
ray engine, and DDP training epoch time with 1 against 2 processes.

Checking: ``--pairs`` random pairs (inline traces of 1..30 steps over a, b, c, one of 8
formulas) in a JSON Lines pairs file, each engine writing a JSON Lines report. The ray engine
runs on a local cluster of ``--cpus`` CPUs started before the clock starts (a cluster is
started once and serves many runs); its first batches also pay the workers' imports. The
verdicts of both engines are compared row by row. Throughput is pairs per second of wall
time, reading the pairs file and writing the report included.

Dataset (``--data N``): ``KitchenDataset.build(N)`` (v2 episodes, no speech) on the local
engine and as Ray tasks on the same local cluster, each with its own empty plan cache (both
plan every episode); the samples are compared (instruction, layout, trajectory: they must be
the same).

Training (``--ddp``): the Trainer on a small real regression task (an MLP 64-512-512-1, mean-squared
loss, 8192 rows in batches of 512, no dropout), ``--epochs`` epochs, 1 process against 2 processes
(:func:`ltlkit.neural.training.distributed.launch`, gloo, DDP, one torch thread each); the
1-process baseline is the faster of 1 and 2 torch threads (the best single process); the
mean epoch time of the epochs after the first, and the last losses of both (they must agree).
Beside it, the ceiling: two independent processes (no group, no all-reduce) each training on
half the rows in half-size batches at the same time, which is what two DDP ranks compute; on a
shared machine whose other load takes a core, no 2-process scheme beats that ratio.

The load average is printed beside the figures: the machine may be shared. The last line is
JSON.

    python benchmarks/distributed.py [--pairs 100000] [--cpus 2] [--batch-size 2000] [--ddp]
                                     [--data 200] [--no-check]
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import random
import tempfile
import time
from pathlib import Path

FORMULAS = ["F a", "G (a -> F b)", "a U b", "G !c & F b", "X[!] a", "G F a", "F G !b",
            "(a U b) & F c"]


def write_pairs(path: Path, n: int, seed: int = 0) -> None:
    rng = random.Random(seed)
    with path.open("w") as fh:
        for i in range(n):
            steps = [[x for x in "abc" if rng.random() < 0.4] for _ in range(rng.randint(1, 30))]
            fh.write(json.dumps({"formula": FORMULAS[i % len(FORMULAS)],
                                 "trace": json.dumps(steps)}) + "\n")


def bench_check(n: int, cpus: int, batch_size: int) -> dict:
    import ray

    import ltlkit

    with tempfile.TemporaryDirectory() as tmp:
        pairs = Path(tmp) / "pairs.jsonl"
        write_pairs(pairs, n)
        t0 = time.perf_counter()
        local = ltlkit.check_many(pairs, report=Path(tmp) / "local.jsonl",
                                  batch_size=batch_size)
        t_local = time.perf_counter() - t0
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
        try:
            t0 = time.perf_counter()
            remote = ltlkit.check_many(pairs, engine="ray", report=Path(tmp) / "ray.jsonl",
                                       batch_size=batch_size)
            t_ray = time.perf_counter() - t0
        finally:
            ray.shutdown()
    same = [r["verdict"] for r in local.rows] == [r["verdict"] for r in remote.rows]
    return {"pairs": n, "cpus": cpus, "batch_size": batch_size,
            "local_pairs_per_s": round(n / t_local), "ray_pairs_per_s": round(n / t_ray),
            "local_s": round(t_local, 2), "ray_s": round(t_ray, 2),
            "speedup": round(t_local / t_ray, 3), "verdicts_identical": same}


class _Task:
    """A real regression task (the Trainer's Pathway protocol); ``rows`` of the 8192 (batches
    of ``batch`` rows)."""

    def __init__(self, rows: int = 8192, batch: int = 512) -> None:
        import torch

        g = torch.Generator().manual_seed(1)
        self.x = torch.randn(8192, 64, generator=g)[:rows]
        self.batch = batch
        self.y = torch.sin(self.x @ torch.randn(64, generator=g))  # (rows,)
        self.model = torch.nn.Sequential(torch.nn.Linear(64, 512), torch.nn.Tanh(),
                                         torch.nn.Linear(512, 512), torch.nn.Tanh(),
                                         torch.nn.Linear(512, 1))
        self.opt = torch.optim.Adam(self.model.parameters(), lr=1e-3)

    def modules(self):
        return {"model": self.model}

    def optimizers(self):
        return {"opt": self.opt}

    def train_loader(self):
        import torch

        perm = torch.randperm(len(self.x))
        b = self.batch
        return [{"x": self.x[perm[i:i + b]], "y": self.y[perm[i:i + b]]}
                for i in range(0, len(self.x), b)]

    def train_batch(self, batch):
        loss = (self.model(batch["x"]).squeeze(-1) - batch["y"]).pow(2).mean()
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        return {"loss": float(loss.detach())}

    def validate(self):
        return {}


def bench_data(n: int, cpus: int) -> dict:
    import numpy as np
    import ray

    from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset

    built, seconds = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for engine in ("local", "ray"):
            if engine == "ray":  # the cluster starts before the clock, as for check_many
                ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
            try:
                t0 = time.perf_counter()
                built[engine] = KitchenDataset.build(n, 0, config=DatasetConfig(engine=engine),
                                                     plan_cache=Path(tmp) / engine)
                seconds[engine] = time.perf_counter() - t0
            finally:
                if engine == "ray":
                    ray.shutdown()
    same = all(a.to_row() == b.to_row() and np.array_equal(a.trajectory.points,
                                                           b.trajectory.points)
               for a, b in zip(built["local"], built["ray"], strict=True))
    return {"samples": n, "cpus": cpus, "local_s": round(seconds["local"], 2),
            "ray_s": round(seconds["ray"], 2),
            "speedup": round(seconds["local"] / seconds["ray"], 3), "samples_identical": same}


def _fit(folder: str, epochs: int, threads: int, rank: int) -> list[dict]:
    import torch

    from ltlkit.neural.models.config import TrainConfig
    from ltlkit.neural.training.trainer import Trainer, seed_everything

    torch.set_num_threads(threads)
    seed_everything(0)
    return Trainer(_Task(), TrainConfig(epochs=epochs, warmup_epochs=0),
                   f"{folder}/rank{rank}", progress=False).fit()


def _fit_half(folder: str, epochs: int, rank: int) -> list[dict]:
    """One of two independent processes (no group, no all-reduce): half the rows of every
    batch, as a DDP rank computes; the most two processes can give on this machine now."""
    import torch

    from ltlkit.neural.models.config import TrainConfig
    from ltlkit.neural.training.trainer import Trainer, seed_everything

    torch.set_num_threads(1)
    seed_everything(0)
    return Trainer(_Task(4096, 256), TrainConfig(epochs=epochs, warmup_epochs=0),
                   f"{folder}/half{rank}", progress=False).fit()


def _ceiling(folder: str, epochs: int) -> float:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        runs = list(ex.map(functools.partial(_fit_half, folder, epochs), range(2)))
    times = [float(r["time_s"]) for rows in runs for r in rows[1:]]
    return sum(times) / len(times)


def bench_ddp(epochs: int) -> dict:
    from ltlkit.neural.training.distributed import launch

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, n, threads in (("1proc_1thread", 1, 1), ("1proc_2threads", 1, 2),
                                 ("2proc", 2, 1)):
            rows = launch(functools.partial(_fit, f"{tmp}/{name}", epochs, threads), n)
            times = [float(r["time_s"]) for r in rows[1:]] or [float(rows[0]["time_s"])]
            out[name] = {"epoch_s": round(sum(times) / len(times), 3),
                         "last_loss": rows[-1]["train_loss"]}
        ceiling = _ceiling(tmp, epochs)
    best = min(("1proc_1thread", "1proc_2threads"), key=lambda k: out[k]["epoch_s"])
    return {"epochs": epochs, "epoch_s_1proc_1thread": out["1proc_1thread"]["epoch_s"],
            "epoch_s_1proc_2threads": out["1proc_2threads"]["epoch_s"],
            "epoch_s_1proc": out[best]["epoch_s"], "baseline": best,
            "epoch_s_2proc": out["2proc"]["epoch_s"],
            "speedup": round(out[best]["epoch_s"] / out["2proc"]["epoch_s"], 3),
            "epoch_s_2_independent_halves": round(ceiling, 3),
            "ceiling_speedup": round(out[best]["epoch_s"] / ceiling, 3),
            "last_loss_1proc": out[best]["last_loss"],
            "last_loss_2proc": out["2proc"]["last_loss"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=100_000)
    ap.add_argument("--cpus", type=int, default=2)
    ap.add_argument("--batch-size", type=int, default=2000)
    ap.add_argument("--ddp", action="store_true", help="also time DDP training")
    ap.add_argument("--no-check", action="store_true", help="skip the checking benchmark")
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--data", type=int, default=0, metavar="N",
                    help="also time data build of N samples, local against ray (0: skip)")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # idle OpenMP threads must not spin
    result: dict = {"load_average_before": os.getloadavg()}
    if not args.no_check:
        check = bench_check(args.pairs, args.cpus, args.batch_size)
        print(f"check_many on {check['pairs']:,} pairs: local {check['local_pairs_per_s']:,}/s "
              f"({check['local_s']} s), ray on {check['cpus']} CPUs "
              f"{check['ray_pairs_per_s']:,}/s ({check['ray_s']} s): {check['speedup']}x; "
              f"verdicts identical: {check['verdicts_identical']}")
        result["check"] = check
    if args.data:
        data = bench_data(args.data, args.cpus)
        print(f"data build of {data['samples']} samples: local {data['local_s']} s, ray on "
              f"{data['cpus']} CPUs {data['ray_s']} s: {data['speedup']}x; samples identical: "
              f"{data['samples_identical']}")
        result["data"] = data
    if args.ddp:
        ddp = bench_ddp(args.epochs)
        print(f"DDP epoch: 1 process {ddp['epoch_s_1proc']} s (best of 1 thread "
              f"{ddp['epoch_s_1proc_1thread']} s, 2 threads {ddp['epoch_s_1proc_2threads']} s), "
              f"2 processes {ddp['epoch_s_2proc']} s: {ddp['speedup']}x; last loss "
              f"{ddp['last_loss_1proc']:.6f} vs {ddp['last_loss_2proc']:.6f}; two independent "
              f"processes on half the rows each (no all-reduce: the most two processes can "
              f"give now) {ddp['epoch_s_2_independent_halves']} s: {ddp['ceiling_speedup']}x")
        result["ddp"] = ddp
    result["load_average_after"] = os.getloadavg()
    print(f"load average before {result['load_average_before']}, after "
          f"{result['load_average_after']}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
