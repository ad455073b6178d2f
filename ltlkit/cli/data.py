"""``ltlkit data``: build the embedded kitchen dataset, or load and measure NatSGLD.

``ltlkit data build [--n N] [--seed S] --out DIR`` writes ``samples.csv`` (one readable row per
sample: split, layout id, instruction, task, formula, ...), ``arrays.npz`` (trajectories,
gestures, scene images ``(N, 64, 64, 3)`` uint8 with ``has_scene``, speech embeddings, ids,
splits, layout ids, observed lengths), ``layouts.json`` (each layout id's workspace document),
``scaler.json`` (the trajectory scaler fitted on the training split), ``summary.json`` and
``samples.png`` (a contact sheet: a few layouts with their demonstrations, and their scenes).
Every demonstration is re-checked by the Monitor in its own layout before anything is written;
exit status 1 if one fails. ``--workers K`` draws episodes in K processes, ``--engine ray``
as Ray tasks (on the cluster at ``--address``, else ``RAY_ADDRESS``, else a local one): the
samples, and so every file but ``summary.json``'s timings, are the same (each episode is drawn
from its own ``(seed, sample index)`` stream).

``ltlkit data natsgld ROOT`` prints the loader report (rows read / aligned / rejected by reason)
and the zero-shot intent accuracy per participant, without and with session context.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import sys
import time
from pathlib import Path
from typing import Any

from ltlkit._io import atomic_path, atomic_write
from ltlkit.cli._common import Output, check_outputs, ensure_dir
from ltlkit.errors import ConfigError, DataError

#: the files ``data build`` writes into its --out folder
BUILD_FILES = ("samples.csv", "arrays.npz", "layouts.json", "scaler.json", "summary.json",
               "samples.png")

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``data`` subcommand (``build`` and ``natsgld``)."""
    p = sub.add_parser("data", help="build the kitchen dataset or load NatSGLD",
                       description="Build the embedded kitchen dataset, or load NatSGLD and "
                                   "measure zero-shot intent accuracy.")
    inner = p.add_subparsers(dest="data_command", metavar="ACTION")
    b = inner.add_parser("build", help="build the kitchen dataset and write it to DIR")
    b.add_argument("--n", type=int, default=2000, help="number of samples (default 2000)")
    b.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    b.add_argument("--out", required=True, metavar="DIR", help="output directory")
    b.add_argument("--no-speech", action="store_true",
                   help="skip speech embeddings (no sentence model needed)")
    b.add_argument("--plan-cache", metavar="DIR",
                   help="keep plans here between runs (default ~/.cache/ltlkit/plans)")
    b.add_argument("--plot-samples", type=int, default=6, metavar="K",
                   help="demonstrations drawn in samples.png (default 6; 0 = no plot)")
    b.add_argument("--workers", type=int, default=1, metavar="K",
                   help="processes drawing episodes (default 1; the samples do not depend on it)")
    b.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="draw episodes here (local, the default) or as Ray tasks (ray: pip "
                   "install 'ltlkit[distributed]'); the samples are the same")
    b.add_argument("--address", metavar="ADDR", help="with --engine ray: the Ray cluster to "
                   "join (default: RAY_ADDRESS, else a local cluster for this run)")
    b.add_argument("--json", action="store_true", help="print the summary as JSON")
    b.set_defaults(func=run_build)
    n = inner.add_parser("natsgld", help="load NatSGLD: report and zero-shot intent accuracy")
    n.add_argument("root", metavar="ROOT", help="NatSGLD folder (metadata CSV + events/)")
    n.add_argument("--utterances", choices=("metadata", "events"), default="metadata",
                   help="metadata CSV rows (default) or every speech event of the .dat files")
    n.add_argument("--no-intent", action="store_true", help="only the loader report")
    n.add_argument("--json", action="store_true", help="print JSON")
    n.set_defaults(func=run_natsgld)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``ltlkit data`` without an action: bad input."""
    raise ConfigError("ltlkit data needs an action: build or natsgld (see ltlkit data -h)")


def run_build(args: argparse.Namespace) -> int:
    """Build, verify and write the kitchen dataset."""
    import numpy as np

    from ltlkit.neural.data.embeddings import default_cache_dir
    from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset

    if args.n < 1:
        raise ConfigError(f"--n must be >= 1, got {args.n}")
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if args.address and args.engine != "ray":
        raise ConfigError("--address goes with --engine ray")
    if args.engine == "ray" and args.workers > 1:
        raise ConfigError("--workers goes with the local engine; with --engine ray the "
                          "cluster's CPUs draw the episodes")
    check_outputs(Output("--out", args.out, folder=True, writes=BUILD_FILES),
                  Output("--plan-cache", args.plan_cache, folder=True))
    out = ensure_dir(args.out)
    t0 = time.perf_counter()
    cache = Path(args.plan_cache) if args.plan_cache else default_cache_dir().parent / "plans"
    embedder = None
    if not args.no_speech:
        from ltlkit.neural.data.embeddings import Embedder

        embedder = Embedder(progress=True)
    from ltlkit._progress import progress_lines

    with progress_lines():  # a bar on a terminal, else a line per stage on stderr
        data = KitchenDataset.build(args.n, args.seed, embedder=embedder, plan_cache=cache,
                                    progress=True, config=DatasetConfig(workers=args.workers,
                                                         engine=args.engine,
                                                         address=args.address))
    verified = _verify(data)
    summary = {**data.summary(), "monitor_recheck": verified,
               "total_seconds": round(time.perf_counter() - t0, 1)}
    empty = [name for name, split in summary["splits"].items() if not split["samples"]]
    if empty:
        print(f"warning: the {', '.join(empty)} split(s) are empty: {args.n} samples over "
              f"too few participants; raise --n", file=sys.stderr)
    _write_csv(out / "samples.csv", data)  # each file replaced atomically
    with atomic_path(out / "arrays.npz", error=DataError) as tmp:
        np.savez_compressed(tmp, **_arrays(data))
    layouts = {s.layout_id: s.workspace.to_dict() for s in data if s.workspace is not None}
    atomic_write(out / "layouts.json", json.dumps(layouts, sort_keys=True), error=DataError)
    with atomic_path(out / "scaler.json", error=DataError) as tmp:
        _scaler(data).save(tmp)
    if args.plot_samples > 0:
        _plot(data, out / "samples.png", args.plot_samples)
    atomic_write(out / "summary.json", json.dumps(summary, indent=2), error=DataError)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        sizes = ", ".join(f"{k} {v['samples']}" for k, v in summary["splits"].items())
        print(f"wrote {len(data)} samples to {out} ({sizes}); demonstrations verified by the "
              f"Monitor: {verified['satisfied']}/{verified['checked']}; "
              f"{summary['total_seconds']:.1f} s in all (dataset "
              f"{data.stats['build_seconds']:.1f} s, the rest speech embedding and files)")
    return 0 if verified["satisfied"] == verified["checked"] == len(data) else 1


def _verify(data: Any) -> dict[str, int]:
    """Re-check every demonstration in its own layout with a fresh Monitor per formula."""
    import numpy as np

    from ltlkit.monitor import Monitor
    from ltlkit.workspace import Workspace

    kitchen = Workspace.kitchen()
    checked = ok = 0
    for s in data:
        if s.trajectory is None:
            continue
        ws = s.workspace or kitchen
        mon = Monitor(str(s.formula), "finite")
        cols = [ws.aps.index(a) for a in mon.aps]
        checked += 1
        ok += int(mon.check_batch(ws.label(np.asarray(s.trajectory.points)[None])[..., cols])
                  .satisfied[0])
    return {"checked": checked, "satisfied": ok}


def _write_csv(path: Path, data: Any) -> None:
    rows = [s.to_row() for s in data]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write(path, buf.getvalue(), error=DataError)


def _arrays(data: Any) -> dict[str, Any]:
    import numpy as np

    from ltlkit.neural.data.tasks import ACTIONS, OBJECTS, TASK_LABELS

    samples = list(data)
    frames = max([len(s.gesture) for s in samples if s.gesture is not None] or [1])
    gest = np.zeros((len(samples), frames, 18, 3), np.float32)  # (N, Fmax, 18, 3)
    glen = np.zeros(len(samples), np.int64)
    for i, s in enumerate(samples):
        if s.gesture is not None:
            gest[i, :len(s.gesture)] = s.gesture
            glen[i] = len(s.gesture)
    size = next((s.scene.shape[0] for s in samples if s.scene is not None), 64)
    scene = np.zeros((len(samples), size, size, 3), np.uint8)  # (N, S, S, 3)
    for i, s in enumerate(samples):
        if s.scene is not None:
            scene[i] = s.scene
    splits = ("train", "val", "test")
    out = {"traj": np.stack([s.trajectory.points for s in samples]).astype(np.float32),
           "gesture": gest, "gesture_len": glen, "scene": scene,
           "has_scene": np.array([s.scene is not None for s in samples]),
           "task_id": np.array([TASK_LABELS.index(s.task) for s in samples]),
           "action_id": np.array([ACTIONS.index(s.action) for s in samples]),
           "object_id": np.array([OBJECTS.index(s.object) for s in samples]),
           "split": np.array([splits.index(s.split) for s in samples]),
           "observed": np.array([s.observed for s in samples], np.int64),
           "layout_id": np.array([s.layout_id for s in samples]),
           "uid": np.array([s.uid for s in samples])}
    if all(s.speech is not None for s in samples):
        out["speech"] = np.stack([s.speech for s in samples])  # (N, E)
    return out


def _scaler(data: Any) -> Any:
    import numpy as np

    from ltlkit.neural.data.preprocess import TrajectoryScaler, displacements, fit_trajectory

    fitted = [fit_trajectory(s.trajectory.points[:, :2]) for s in data.split("train") or data]
    return TrajectoryScaler.fit(np.stack([displacements(p) for p, _ in fitted]),
                                np.stack([m for _, m in fitted]))


def _plot(data: Any, path: Path, k: int) -> None:
    """A contact sheet: ``k`` episodes of different tasks over their layouts, their scenes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ltlkit.cli._common import save_figure
    from ltlkit.neural.data.tasks import TASKS
    from ltlkit.workspace import Workspace

    wanted = [TASKS[round(i * (len(TASKS) - 1) / max(k - 1, 1))].label for i in range(k)]
    first: dict[str, Any] = {}
    for s in data:
        first.setdefault(s.task, s)
    chosen = [first[t] for t in dict.fromkeys(wanted) if t in first]
    fig, axes = plt.subplots(2, len(chosen), figsize=(3.2 * len(chosen), 6.6), squeeze=False)
    for j, s in enumerate(chosen):
        ws = s.workspace or Workspace.kitchen()
        ws.plot(axes[0, j], [s.trajectory], title=f"{s.task} ({s.split})\n{s.instruction[:34]}")
        axes[0, j].title.set_fontsize(7)
        axes[0, j].tick_params(labelsize=6)
        if s.scene is not None:
            axes[1, j].imshow(s.scene)
        axes[1, j].set_title(f"scene {s.layout_id}", fontsize=7)
        axes[1, j].axis("off")
    fig.suptitle(f"{len(chosen)} episodes: layout with its verified demonstration, and the "
                 "top-down scene", fontsize=9)
    save_figure(fig, path, dpi=110)


def run_natsgld(args: argparse.Namespace) -> int:
    """Print the NatSGLD loader report and zero-shot intent accuracy per participant."""
    from ltlkit.neural.data.natsgld import is_instruction, load_natsgld

    samples, report = load_natsgld(args.root, utterances=args.utterances)
    result: dict[str, Any] = {"report": report.to_dict()}
    lines = [report.summary()]
    if not args.no_intent:
        from ltlkit.neural.intent import IntentClassifier, evaluate_intent

        usable = [s for s in samples if is_instruction(s.instruction)]
        clf = IntentClassifier()
        result["intent"] = {"utterances": len(usable)}
        lines.append(f"zero-shot intent on {len(usable)} aligned utterances of >= 3 words "
                     "(fillers excluded):")
        for ctx in ("none", "session"):
            rep = evaluate_intent(clf, usable, context=ctx)
            result["intent"][rep.mode] = rep.to_dict()
            per = ", ".join(f"P{p} {c}/{n} ({c / n:.1%})"
                            for p, (c, n) in sorted(rep.per_participant.items()))
            lines.append(f"  {rep.mode}: {rep.accuracy:.1%} overall; {per}")
    print(json.dumps(result, indent=2) if args.json else "\n".join(lines))
    return 0
