"""``ltlkit demo``: the whole method on the embedded kitchen, in a few minutes.

Trains a small adversarial generator if none is cached (a few minutes on two cores; progress
bars on a terminal, one line per stage and epoch on stderr otherwise), then for three
instructions: intent → LTL template → generator samples → smoothing onto the bounds → monitor,
with repair and the planner as fall-backs. Writes each trajectory, its plot and its
certificate, re-verifies every certificate independently, and prints a summary table.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

__all__ = ["INSTRUCTIONS", "register", "run"]

#: the demo's instructions, in the style of the NatSGLD speech
INSTRUCTIONS = (
    "uh Baxter, pick up the onion and put it on the cutting board",
    "turn on the burner under the pot",
    "okay now pour the soup from the pot into the bowl",
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="train a small model (if needed) and generate three "
                       "certified trajectories in the kitchen", description=__doc__)
    p.add_argument("--out", default="demo", help="output folder (default: ./demo)")
    p.add_argument("--retrain", action="store_true", help="train again even if cached")
    p.add_argument("--no-train", action="store_true",
                   help="do not train: zero-shot intent and the planner only")
    p.add_argument("--samples", type=int, default=16, help="generator samples per instruction")
    p.add_argument("--vmax", type=float, default=1.0, help="speed bound (default 1.0)")
    p.add_argument("--amax", type=float, default=8.0, help="acceleration bound (default 8.0)")
    p.add_argument("--dt", type=float, default=0.1, help="time step (default 0.1)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ltlkit.cli._common import Input, Output, check_outputs, ensure_dir
    from ltlkit.cli.generate import save_plot
    from ltlkit.generation import generate
    from ltlkit.neural.bundle import ModelBundle

    cache = None if args.no_train else _run_dir()  # read (and maybe trained) by _model
    check_outputs(Output("--out", args.out, folder=True),
                  inputs=[Input("the model cache ($LTLKIT_CACHE)", cache, folder=True)])
    out = ensure_dir(args.out)
    t0 = time.perf_counter()
    bundle = None if args.no_train else _model(args.retrain)
    print(f"models: {bundle if bundle is not None else 'none (zero-shot + planner)'}")
    rows, results = [], []
    for i, text in enumerate(INSTRUCTIONS, start=1):
        g = generate(text, workspace="kitchen", start=(0.1, 0.1), n_samples=args.samples,
                     vmax=args.vmax, amax=args.amax, dt=args.dt,
                     model=bundle if bundle is not None else ModelBundle())
        stem = out / f"{i}_{g.task or 'task'}"
        g.trajectory.save(stem.with_suffix(".csv"))
        g.certificate.save(stem.with_suffix(".cert.json"))
        save_plot(g, stem.with_suffix(".png"))
        problems = g.certificate.verify(g.trajectory, "kitchen")  # what `ltlkit check` does
        rows.append(_row(i, g, problems))
        results.append(g)
    _overview(results, out / "overview.png")
    print(_table(rows))
    first = out / f"1_{results[0].task or 'task'}"
    print(f"\nwrote {out}/: per instruction a trajectory (.csv), a plot (.png) and a certificate "
          f"(.cert.json); overview.png. Re-check one independently with:\n  ltlkit check "
          f"--certificate {first}.cert.json {first}.csv")
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0 if all(r["certified"] == "yes" for r in rows) else 1


def _run_dir() -> Path:
    from ltlkit.neural.pretrained import default_run_dir

    return default_run_dir() / "gan-fast"


def _model(retrain: bool) -> Any:
    """The cached demo generator, trained now if missing or made by an older ltlkit (fast
    settings)."""
    from ltlkit._progress import progress_lines
    from ltlkit.cli._common import Output, check_outputs
    from ltlkit.neural.bundle import ModelBundle
    from ltlkit.neural.pretrained import train_default
    from ltlkit.neural.training.experiment import read_run, run_is_current

    run_dir = _run_dir()
    # a cached run from before grounded tokens still loads, but its samples ignore the layout:
    # the demo retrains it (a run the user trained keeps working as it was trained)
    stale = (run_dir / "model.safetensors").is_file() and (
        not run_is_current(run_dir) or not read_run(run_dir)[0].model.grounding)
    if retrain or stale or not (run_dir / "model.safetensors").is_file():
        check_outputs(Output("the model cache ($LTLKIT_CACHE)", run_dir, folder=True))
        why = " (the cached one was trained by an older ltlkit)" if stale else ""
        print(f"training the demo generator into {run_dir} (fast settings){why} ...",
              flush=True)  # before the progress lines on stderr, also when both go to one log
        with progress_lines():
            train_default("gan", run_dir, fast=True, force=retrain or stale, progress=True)
    return ModelBundle.open(run_dir)


def _row(i: int, g: Any, problems: list[str]) -> dict[str, str]:
    from ltlkit.cli.generate import source_text

    c = g.certificate
    n = g.counts
    return {"#": str(i), "task": g.task or "-", "formula": str(g.formula),
            "source": source_text(g), "sat raw/smoothed": f"{n['satisfied_raw']}/"
            f"{n['satisfied_smoothed']} of {n['samples']}",
            "verdict": c.verdict, "max v": f"{c.max_speed:.2f}", "max a": f"{c.max_accel:.2f}",
            "certified": "yes" if not problems and c.ok else "NO"}


def _table(rows: list[dict[str, str]]) -> str:
    keys = list(rows[0])
    width = {k: max(len(k), *(len(r[k]) for r in rows)) for k in keys}
    width["formula"] = min(width["formula"], 48)
    line = "  ".join(k.ljust(width[k]) for k in keys)
    body = ["  ".join((r[k] if len(r[k]) <= width[k] else r[k][:width[k] - 3] + "...")
                      .ljust(width[k]) for k in keys) for r in rows]
    return "\n".join([line, "-" * len(line), *body])


def _overview(results: list[Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ltlkit.cli._common import save_figure

    fig, axes = plt.subplots(1, len(results), figsize=(6 * len(results), 6),
                             constrained_layout=True)
    for ax, g in zip(axes, results, strict=True):
        g.workspace.plot(ax=ax, trajectories=[g.trajectory],
                         title=f"{g.instruction}\n{g.formula}\n({g.source}, "
                               f"{g.certificate.verdict})")
        ax.title.set_fontsize(8)
    save_figure(fig, path, dpi=110)
