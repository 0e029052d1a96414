"""`python -m bench NAME [args...]`: run one benchmark; its last output line is one JSON object.

Each benchmark is a module `bench/NAME.py` with `run(argv: list[str]) -> dict`. Benchmarks measure
a baseline and the candidate side by side in one process and report ratios, never bare times.
"""

from __future__ import annotations

import importlib
import json
import pkgutil
import sys

import bench


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    names = sorted(
        m.name for m in pkgutil.iter_modules(bench.__path__) if not m.name.startswith("_")
    )
    if not argv or argv[0] not in names:
        print(
            f"usage: python -m bench NAME [args]; NAME is one of: {', '.join(names)}",
            file=sys.stderr,
        )
        return 2
    figures = importlib.import_module(f"bench.{argv[0]}").run(argv[1:])
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
