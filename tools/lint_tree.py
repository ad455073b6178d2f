"""Mirror the installed layout of ltlkit into one folder, for import-linter.

pyproject maps the top-level folders grammar/, synthesis/ and neural/ into the ``ltlkit``
namespace (package-dir), so the import graph of ``ltlkit`` spans four folders; import-linter
(grimp) walks only the folder of the root package. This copies ``ltlkit/`` and the three pillars
into ``OUT/ltlkit`` (Python files only), where ``lint-imports`` sees the package as installed.

Usage: python tools/lint_tree.py OUT
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PILLARS = {"ltlkit": "ltlkit", "grammar": "ltlkit/grammar", "synthesis": "ltlkit/synthesis",
           "neural": "ltlkit/neural"}


def main(out: Path) -> None:
    target = out / "ltlkit"
    if target.exists():
        shutil.rmtree(target)
    for src, dst in PILLARS.items():
        for path in sorted((ROOT / src).rglob("*.py")):
            rel = path.relative_to(ROOT / src)
            dest = out / dst / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, dest)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[-1])
    main(Path(sys.argv[1]))
