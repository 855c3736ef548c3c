"""Compare two ``sharp solve --json`` results, leaving out what a run cannot repeat (wall times,
the floating-point profile record): a refactoring that keeps behaviour leaves them equal.

    python tools/compare_solve_json.py before.json after.json

Prints each difference and ``EQUAL`` or the count; exits 1 when they differ.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def strip(x: Any) -> Any:
    """``x`` without its timing entries (keys ending in ``_s`` or holding ``time``)."""
    if isinstance(x, dict):
        return {
            k: strip(v)
            for k, v in x.items()
            if not (k.endswith("_s") or "time" in k or k == "numerics")
        }
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x


def diff(x: Any, y: Any, path: str = "") -> int:
    """Print the differences between ``x`` and ``y`` (NaN equals NaN); how many."""
    if type(x) is not type(y):
        print("type", path, x, y)
        return 1
    if isinstance(x, dict):
        n = 0
        for k in sorted(set(x) | set(y)):
            if k not in x or k not in y:
                print("key", f"{path}/{k}")
                n += 1
            else:
                n += diff(x[k], y[k], f"{path}/{k}")
        return n
    if isinstance(x, list):
        if len(x) != len(y):
            print("length", path, len(x), len(y))
            return 1
        return sum(diff(u, v, f"{path}[{i}]") for i, (u, v) in enumerate(zip(x, y, strict=True)))
    if x != y and not (x != x and y != y):
        print("value", path, x, y)
        return 1
    return 0


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    a, b = (strip(json.loads(Path(p).read_text(encoding="utf-8"))) for p in argv)
    n = diff(a, b)
    print("EQUAL" if n == 0 else f"{n} differences")
    return 0 if n == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
