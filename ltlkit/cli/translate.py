"""``ltlkit translate "INSTRUCTION" [--workspace FILE|kitchen] [--props a,b,c] [--json]``.

Translates an English instruction into an LTL formula over the workspace's propositions (or
the ``--props`` names): which words name which region, the lifted formula over placeholders,
the grounded formula and the next best alternatives. Every formula printed is valid
(grammar-constrained decoding). A phrase that names nothing in the workspace is an error
(exit 2) naming it; so are an empty instruction, bad ``--props`` and a bad workspace file.
The default model is trained once on first use (a minute or two) and cached; ``--model RUN``
uses a run of ``ltlkit train translator``.
"""
from __future__ import annotations

import argparse
import json

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``translate`` subcommand."""
    p = sub.add_parser("translate", help="translate an instruction into LTL over a workspace",
                       description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("instruction", nargs="+", help="the instruction (one or more, each quoted)")
    p.add_argument("--workspace", default=None, metavar="FILE|kitchen",
                   help="workspace whose regions (names, aliases, descriptions) are the "
                        "propositions (default: kitchen)")
    p.add_argument("--props", default=None, metavar="a,b,c",
                   help="comma-separated proposition names instead of a workspace")
    p.add_argument("--model", default=None, metavar="RUN",
                   help="a translator run folder (default: the cached default model)")
    p.add_argument("--beam", type=int, default=4, metavar="K", help="beam size (default 4)")
    p.add_argument("--json", action="store_true", help="print JSON (one object per line)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Translate each instruction; 0 on success (bad input exits 2 via main)."""
    from ltlkit.errors import ConfigError

    if args.props is not None and args.workspace is not None:
        raise ConfigError("--props and --workspace exclude each other: give one")
    if args.beam < 1:
        raise ConfigError(f"--beam must be >= 1, got {args.beam}")
    props: object
    if args.props is not None:
        props = [p.strip() for p in args.props.split(",")]
        if not all(props):
            raise ConfigError(f"--props: an empty name in {args.props!r}")
    else:
        from ltlkit.workspace import Workspace

        props = Workspace.resolve(args.workspace or "kitchen")
    from ltlkit._progress import progress_lines
    from ltlkit.translation import translate

    with progress_lines():
        out = translate(list(args.instruction), props, model=args.model, beam_size=args.beam,
                        progress=not args.no_progress)
    for t in out:
        if args.json:
            print(json.dumps(t.to_dict()))
            continue
        print(f"instruction: {t.utterance}")
        print(f"formula:     {t.formula}")
        print(f"lifted:      {t.lifted}")
        for g in t.groundings:
            print(f"  {g.span!r:28s} -> {g.proposition} ({g.method}, {g.score:.2f}, "
                  f"{g.placeholder})")
        for f, s in t.alternatives:
            print(f"  alternative: {f}  (log p {s:.2f})")
    return 0
