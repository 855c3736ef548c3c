"""Side by side: the success and time to policy of ``sharp solve`` results, one column per folder.

Each folder holds ``task<k>.json`` files (``tools/solve_suite.py`` writes them; any ``--json`` of
``sharp solve`` will do). Prints a markdown table, or writes it with ``--out``.

    python tools/compare_solves.py docs/results/solve_profiles/limo-s1-* --out table.md
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path


def _cell(path: Path) -> str:
    if not path.exists():
        return "-"
    result = json.loads(path.read_text())
    if result.get("status") != "solved":
        return f"`{result.get('status')}`"
    ttp = result.get("time_to_policy_s")
    ttp_text = f"{ttp:.1f} s" if isinstance(ttp, float) and math.isfinite(ttp) else "-"
    return f"{result['success_rate']:.0%}, {ttp_text}"


def table(folders: list[Path]) -> str:
    tasks = sorted(
        {m.group(1) for f in folders for p in f.glob("task*.json")
         if (m := re.fullmatch(r"task(.+)\.json", p.name))},
        key=lambda t: (len(t), t),
    )  # fmt: skip
    lines = [
        "| task | " + " | ".join(f.name for f in folders) + " |",
        "|---|" + "---|" * len(folders),
    ]
    for task in tasks:
        cells = [_cell(f / f"task{task}.json") for f in folders]
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    missing = [str(f) for f in args.folders if not f.is_dir()]
    if missing:
        print(f"compare_solves: not a folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    text = table(args.folders)
    if args.out is None:
        print(text, end="")
    else:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
