"""Write the README's headline results table from the committed benchmark runs.

    python tools/readme_results.py [--check]

The table between the ``<!-- headline ... -->`` markers of README.md is generated from
``docs/results/headline/results.jsonl`` (``sharp bench`` output, one line per run with the commit
it ran); ``--check`` exits 1 if the README's table differs from what the runs give
(``tests/test_readme.py`` checks so), so no number in it is copied by hand.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RESULTS = ROOT / "docs" / "results" / "headline" / "results.jsonl"
BLOCK = re.compile(r"(<!-- headline[^>]*-->\n)(.*?)(<!-- /headline -->)", re.S)


def headline(results: Path = RESULTS) -> str:
    """The generated block: the summary table and where its runs come from."""
    from sharp_mj.bench.harness import read_results
    from sharp_mj.bench.report import summary_table

    runs = read_results(results)
    commits = sorted({str(run.get("commit")) for run in runs})
    profiles = sorted({f"{run.get('budget_s'):.0f} s" for run in runs})
    lines = summary_table(runs)
    lines += [
        "",
        f"{len(runs)} runs of `sharp bench` (budget {', '.join(profiles)} per run, 20 noisy "
        f"executions per policy, seed 0), commit {', '.join(commits)}; every run and the "
        "command are in docs/results/headline/.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare, write nothing")
    args = parser.parse_args(argv)
    text = README.read_text(encoding="utf-8")
    match = BLOCK.search(text)
    if match is None:
        print(f"{README}: no <!-- headline --> block", file=sys.stderr)
        return 2
    block = headline()
    if args.check:
        return 0 if match.group(2) == block else 1
    README.write_text(text[: match.start(2)] + block + text[match.end(2) :], encoding="utf-8")
    print(f"wrote the headline table of {README} from {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
