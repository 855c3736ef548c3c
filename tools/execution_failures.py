"""Where do executions fail? Read recordings and tabulate the failed execution episodes.

For every execution episode of the given ``.mcap`` recordings that did not reach the goal, prints
the status, the option active at the end, how many steps that option had been active, the final
configuration, and the speed at the switch into that option. A summary counts failures per
option.

Usage: ``python tools/execution_failures.py runs/bench/standard/recordings/*.mcap``.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from sharp_mj.replay.reader import read_recording


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+", type=Path)
    args = parser.parse_args()
    per_option: Counter[str] = Counter()
    print(
        "| recording | episode | status | option at the end | steps in it | x, y, yaw | speed at switch [m/s] |"
    )
    print("|---|---|---|---|---|---|---|")
    for path in args.recordings:
        recording = read_recording(path)
        for episode in recording.episodes:
            if episode.start.kind != "execution" or episode.end is None:
                continue
            status = episode.end.status
            if status == "reached_goal" or not episode.steps:
                continue
            last = episode.steps[-1]
            option = last.option_id or "-"
            switch = max((s.step for s in episode.switches if s.option_id == option), default=0)
            at_switch = episode.steps[min(switch, len(episode.steps) - 1)]
            speed = float(np.linalg.norm(at_switch.qvel[:2]))
            q = last.configuration
            per_option[f"{path.stem[:40]} {option}"] += 1
            print(
                f"| {path.stem[:40]} | {episode.episode} | {status} | {option} | "
                f"{last.step - switch + 1} | {', '.join(f'{v:.2f}' for v in q)} | {speed:.2f} |"
            )
    print()
    print("| recording, option | failed executions |")
    print("|---|---|")
    for key, count in per_option.most_common():
        print(f"| {key} | {count} |")


if __name__ == "__main__":
    main()
