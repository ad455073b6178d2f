"""``ltlkit train {ltl,staged,gan,embedder,translator}``: train one model into a run folder.

``embedder`` fine-tunes the bundled MiniLM on the kitchen training phrasings
(:mod:`ltlkit.neural.adapt`; ``--steps``, ``--seed``, ``--threads``) into RUN
(``model.safetensors``, ``adapt.json``), for ``IntentClassifier(RUN)``.

``translator`` trains the open-vocabulary instruction→LTL models of ``ltlkit translate``
(lifted seq2seq and span tagger, on the embedded Lang2LTL pairs and kitchen templates);
``--fast`` is the small configuration of the cached default; ``--epochs`` and ``--seed`` apply.

The run folder gets ``config.json``, ``metrics.csv`` (one row per epoch), ``checkpoint.pt``
(resumable), ``model.safetensors`` (final weights), ``test.json`` (held-out metrics) and plots.
"""
from __future__ import annotations

import argparse
import json
import os
from typing import Any

__all__ = ["RUN_FILES", "register", "run"]

#: files of the run folder that no input may be (besides config.json and the plots)
RUN_FILES = ("meta.json", "scaler.json", "metrics.csv", "checkpoint.pt", "model.safetensors",
             "test.json")


def register(sub: Any) -> None:
    p = sub.add_parser("train", help="train an instruction→LTL, staged or adversarial model",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("kind", choices=("ltl", "staged", "gan", "embedder", "translator"),
                   help="ltl: instruction→LTL; staged: LTL→trajectory; "
                        "gan: intent→trajectory; embedder: adapted MiniLM for intent; "
                        "translator: open-vocabulary instruction→LTL (ltlkit translate)")
    p.add_argument("--out", required=True, metavar="RUN", help="run folder, e.g. runs/gan")
    p.add_argument("--epochs", type=int, default=None, metavar="N", help="override epochs")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML/JSON with 'model' and 'train' sections (see "
                        "ltlkit.neural.models.config)")
    p.add_argument("--n-samples", type=int, default=None, metavar="N",
                   help="size of the generated kitchen dataset (train + val + test)")
    p.add_argument("--seed", type=int, default=None, help="seed of weights, noise and shuffling")
    p.add_argument("--resume", action="store_true", help="continue from RUN/checkpoint.pt")
    p.add_argument("--fast", action="store_true",
                   help="the small quick configuration used by the demo")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--json", action="store_true", help="print the test result as JSON")
    p.add_argument("--steps", type=int, default=None, metavar="N",
                   help="embedder: optimiser steps (default 120)")
    p.add_argument("--threads", type=int, default=1, metavar="N",
                   help="embedder: torch CPU threads (default 1)")
    p.add_argument("--nproc", type=int, default=1, metavar="N",
                   help="train in N processes (torch.distributed, gloo on CPU, "
                   "DistributedDataParallel over equal slices of each batch; ltl and staged), "
                   "spawned as torchrun would; the torch threads are shared out among them")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # idle OpenMP threads sleep instead of spinning: ~10x faster on shared CPUs (before torch)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if args.kind == "translator":
        return _translator(args)
    from ltlkit.cli._common import Input, Output, check_outputs

    if args.kind == "embedder":
        return _run_embedder(args)
    # before the dataset and training; config.json is rewritten from --config (resolved), so
    # --config RUN/config.json --resume stays allowed
    check_outputs(Output("--out", args.out, folder=True, writes=RUN_FILES),
                  inputs=[Input("--config", args.config)])
    from ltlkit.neural.models.config import load_run_config
    from ltlkit.neural.training.experiment import FAST_OVERRIDES, train_run

    overrides: dict[str, dict[str, Any]] = {"model": {}, "train": {}}
    if args.fast:
        for section, values in FAST_OVERRIDES[args.kind].items():
            overrides[section].update(values)
    given = {"epochs": args.epochs, "n_samples": args.n_samples, "seed": args.seed}
    overrides["train"].update({k: v for k, v in given.items() if v is not None})
    if args.no_plots:
        overrides["train"]["plot"] = False
    cfg = load_run_config(args.kind, args.config, overrides=overrides)
    from ltlkit._progress import progress_lines

    with progress_lines():  # a bar on a terminal, else one line per epoch on stderr
        if args.nproc != 1:
            result = _train_processes(cfg, args)
        else:
            result = train_run(cfg, args.out, resume=args.resume, progress=not args.no_progress)
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True))
        return 0
    print(f"trained {args.kind} into {args.out} ({result['train_time_s']:.0f} s)")
    for key, value in result.items():
        if isinstance(value, float):
            print(f"  {key:24s} {value:.4f}")
    return 0


def _run_embedder(args: argparse.Namespace) -> int:
    from ltlkit.cli._common import Output, check_outputs

    check_outputs(Output("--out", args.out, folder=True,
                         writes=("adapt.json", "model.safetensors")))
    from ltlkit.neural.adapt import AdaptConfig, adapt_embedder

    given = {"steps": args.steps, "seed": args.seed, "threads": args.threads}
    cfg = AdaptConfig(**{k: v for k, v in given.items() if v is not None})
    record = adapt_embedder(args.out, cfg, progress=not args.no_progress)
    if args.json:
        print(json.dumps(record, indent=2, sort_keys=True))
        return 0
    print(f"adapted MiniLM into {args.out} ({record['train_seconds']:.0f} s, "
          f"{record['pairs']} pairs, loss {record['loss_first']:.3f} -> "
          f"{record['loss_last']:.3f})")
    return 0


def _translator(args: argparse.Namespace) -> int:
    """``ltlkit train translator --out RUN [--fast] [--epochs N] [--seed S]``."""
    from ltlkit.cli._common import Output, check_outputs
    from ltlkit.errors import ConfigError

    for flag, value in (("--config", args.config), ("--n-samples", args.n_samples)):
        if value is not None:
            raise ConfigError(f"{flag} does not apply to the translator")
    if args.resume:
        raise ConfigError("--resume does not apply to the translator (it trains in minutes)")
    from ltlkit.neural.translation.train import FAST, RUN_FILES, TrainConfig, train_translator

    check_outputs(Output("--out", args.out, folder=True, writes=RUN_FILES))
    fields: dict[str, Any] = dict(FAST) if args.fast else {}
    if args.epochs is not None:
        fields["epochs"] = args.epochs
    if args.seed is not None:
        fields["seed"] = args.seed
    from ltlkit._progress import progress_lines

    with progress_lines():
        result = train_translator(args.out, TrainConfig(**fields),
                                  progress_bar=not args.no_progress)
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True))
        return 0
    print(f"trained translator into {args.out} ({result['train_time_s']:.0f} s)")
    for key, value in result.items():
        print(f"  {key:24s} {value:.4f}" if isinstance(value, float) else f"  {key:24s} {value}")
    return 0


def _train_processes(cfg: Any, args: argparse.Namespace) -> dict[str, Any]:
    """``--nproc N``: N ranks of one gloo group; rank 0 writes the run folder, the others a
    scratch folder each (removed at the end)."""
    import dataclasses
    import functools
    import tempfile

    from ltlkit.errors import ConfigError
    from ltlkit.neural.training.distributed import launch

    if args.nproc < 1:
        raise ConfigError(f"--nproc must be >= 1, got {args.nproc}")
    if args.kind == "gan":
        raise ConfigError("--nproc > 1 trains ltl and staged models: the adversarial "
                          "pathway's train_step calls its generator and discriminator "
                          "directly, which DistributedDataParallel cannot wrap")
    threads = max(1, cfg.train.num_threads // args.nproc)
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, num_threads=threads))
    with tempfile.TemporaryDirectory(prefix="ltlkit-ranks-") as scratch:
        rank_fn = functools.partial(_train_rank, cfg, args.out, scratch, args.resume,
                                    not args.no_progress)
        return dict(launch(rank_fn, args.nproc))


def _train_rank(cfg: Any, out: str, scratch: str, resume: bool, progress: bool,
                rank: int) -> dict[str, Any]:
    """One rank of ``--nproc``: the whole run (same data, same seed), through a DDP Trainer."""
    import shutil
    from pathlib import Path

    from ltlkit.neural.training.experiment import train_run

    folder = Path(out) if rank == 0 else Path(scratch) / f"rank{rank}"
    if rank and resume:  # every rank resumes from rank 0's checkpoint
        folder.mkdir(parents=True, exist_ok=True)
        for name in ("checkpoint.pt", "metrics.csv"):
            if (Path(out) / name).exists():
                shutil.copyfile(Path(out) / name, folder / name)
    if rank:
        cfg = _no_plots(cfg)
    return train_run(cfg, folder, resume=resume, progress=progress and rank == 0)


def _no_plots(cfg: Any) -> Any:
    import dataclasses

    return dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, plot=False))
