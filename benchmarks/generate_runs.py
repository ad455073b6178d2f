"""Train the runs the README's ``generate.py`` grounding table (issue 14) compares.

Each variant is the demo's fast GAN (``FAST_OVERRIDES["gan"]``) or the default GAN with one
change, trained with one torch thread and no plots; ``benchmarks/generate.py --model OUT
--split val`` then scores it on its validation episodes (``--split test`` once, at the end).

    python benchmarks/generate_runs.py VARIANT --out runs/NAME [--seed N]

Variants: ``fast`` (the demo's settings: grounded tokens, ``spec_weight`` 0), ``fast-spec0.5``,
``fast-spec2``, ``fast-history0.5`` (``spec_weight`` 0.5, ``history_dropout`` 0.5),
``fast-specfree`` (``spec_weight`` 0.5, ``spec_free``), ``fast-ungrounded`` (``grounding``
off, ``spec_weight`` 0.5: the settings before grounded tokens), ``fast-hd0.9``
(``history_dropout`` 0.9: rows decoded from the start alone, as ``generate`` draws them),
``default`` (``reach_weight`` 3 since issue 14's sixth pass, so the same as
``default-reach3``; 1 in the fifth), ``default-noreach`` (``reach_weight`` 0: the default
before L_reach),
``default-ungrounded``, ``default-hd0.5`` (``history_dropout`` 0.5),
``default-spec1-m0.03`` (``spec_weight`` 1, ``spec_margin`` 0.03), ``default-seed1`` (the
default with training seed 1: the run-to-run spread), ``default-roll4`` (``rollout_passes``
4: longer free-running stretches in training), ``fast-pointer`` and ``default-pointer``
(``pointer``: the decoder's steps point at the grounded regions' centroids),
``fast-pointer-specfree`` (with ``spec_weight`` 0.5 and ``spec_free``), ``fast-reach1``,
``fast-reach3``, ``default-reach1`` and ``default-reach3`` (``reach_weight`` 1 or 3: the
closest approach to each goal in order, and the depth inside avoided regions, on a rollout from
the start alone; ``benchmarks/generate_diagnose.py`` for why), ``default-m0.03``
(``reach_margin`` 0.03: goals pull 3 cm inside their border rather than 1 cm),
``default-reach2-m0.03`` (both: ``reach_weight`` 2, ``reach_margin`` 0.03), and ``ltl-fast``: the
instruction→LTL decoder with its fast settings on the fast GAN's data (600 samples, 8
speakers: the same split, so the GAN's validation and test episodes stay unseen), for
``generate.py --ltl``.
``--seed N`` trains the variant with training seed N (other weights, noise and order; the
data, so its split, stay the same): the run-to-run spread.
"""
from __future__ import annotations

import argparse
import os
import time
from typing import Any

VARIANTS: dict[str, tuple[str, bool, dict[str, Any]]] = {  # name: (kind, fast, model fields)
    "fast": ("gan", True, {}),
    "fast-spec0.5": ("gan", True, {"spec_weight": 0.5}),
    "fast-spec2": ("gan", True, {"spec_weight": 2.0}),
    "fast-history0.5": ("gan", True, {"spec_weight": 0.5, "history_dropout": 0.5}),
    "fast-specfree": ("gan", True, {"spec_weight": 0.5, "spec_free": True}),
    "fast-ungrounded": ("gan", True, {"spec_weight": 0.5, "grounding": False}),
    "fast-hd0.9": ("gan", True, {"history_dropout": 0.9}),
    "default": ("gan", False, {}),
    "default-noreach": ("gan", False, {"reach_weight": 0.0}),  # the default before L_reach
    "default-ungrounded": ("gan", False, {"grounding": False}),
    "default-hd0.5": ("gan", False, {"history_dropout": 0.5}),
    "default-spec1-m0.03": ("gan", False, {"spec_weight": 1.0, "spec_margin": 0.03}),
    "default-seed1": ("gan", False, {}),
    "default-roll4": ("gan", False, {"rollout_passes": 4}),
    "fast-pointer": ("gan", True, {"pointer": True}),
    "fast-pointer-specfree": ("gan", True, {"pointer": True, "spec_weight": 0.5,
                                            "spec_free": True}),
    "default-pointer": ("gan", False, {"pointer": True}),
    "fast-reach1": ("gan", True, {"reach_weight": 1.0}),
    "fast-reach3": ("gan", True, {"reach_weight": 3.0}),
    "default-reach1": ("gan", False, {"reach_weight": 1.0}),
    "default-reach3": ("gan", False, {"reach_weight": 3.0}),
    "default-m0.03": ("gan", False, {"reach_margin": 0.03}),
    "default-reach2-m0.03": ("gan", False, {"reach_weight": 2.0, "reach_margin": 0.03}),
    "ltl-fast": ("ltl", True, {}),
}
TRAIN_FIELDS: dict[str, dict[str, Any]] = {  # variants that change the training loop too
    "default-seed1": {"seed": 1},  # the default again with other weights, noise and order
}


def config(variant: str, seed: int | None = None) -> Any:
    """The :class:`~ltlkit.neural.models.config.RunConfig` of ``variant`` (``seed``: its
    training seed instead of the variant's)."""
    from ltlkit.neural.models.config import load_run_config
    from ltlkit.neural.training.experiment import FAST_OVERRIDES

    kind, fast, model = VARIANTS[variant]
    overrides: dict[str, dict[str, Any]] = {"model": {}, "train": {}}
    if fast:
        for section, values in FAST_OVERRIDES[kind].items():
            overrides[section].update(values)
    if variant == "ltl-fast":  # the fast GAN's data, so its episodes stay unseen
        gan = FAST_OVERRIDES["gan"]["train"]
        overrides["train"].update(n_samples=gan["n_samples"], participants=gan["participants"])
    overrides["model"].update(model)
    overrides["train"].update(TRAIN_FIELDS.get(variant, {}))
    overrides["train"].update(num_threads=1, plot=False)
    if seed is not None:
        overrides["train"]["seed"] = seed
    return load_run_config(kind, overrides=overrides)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("variant", choices=sorted(VARIANTS))
    p.add_argument("--out", required=True, help="run folder to write")
    p.add_argument("--seed", type=int, default=None, help="training seed (default the variant's)")
    args = p.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")

    from ltlkit.neural.training.experiment import train_run

    cfg = config(args.variant, args.seed)
    t0 = time.perf_counter()
    result = train_run(cfg, args.out, progress=False)
    print(f"{args.variant}: trained into {args.out} in {time.perf_counter() - t0:.1f} s "
          f"(training {result['train_time_s']:.1f} s, 1 torch thread, load average "
          f"{os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    main()
