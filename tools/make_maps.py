"""Regenerate the shipped maps of the test environments (tasks/maps/), or check them.

    python tools/make_maps.py                     # write tasks/maps/<env>.yaml, .png, .json
    python tools/make_maps.py --check             # exit 1 if the shipped files differ
    python tools/make_maps.py --pictures docs/maps  # also draw the maps with rooms, doors, tasks

Everything is deterministic: the layouts and tasks are fixed in sharp_mj/environments/building_plans.py and
sharp_mj/environments/buildings.py.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from sharp_mj.core.maps import load_map
from sharp_mj.environments import buildings
from sharp_mj.environments.floorplan import rasterize

_HERE = Path(__file__).resolve().parent
DEFAULT_OUT = _HERE.parent / "tasks" / "maps"


def differences(name: str, shipped: Path, fresh: Path) -> list[str]:
    """How the files of environment ``name`` in ``shipped`` differ from those in ``fresh``."""
    problems = []
    for suffix in (".yaml", ".png", ".json"):
        if not (shipped / f"{name}{suffix}").is_file():
            problems.append(f"{name}{suffix} is missing from {shipped}")
    if problems:
        return problems
    old, new = load_map(shipped / f"{name}.yaml"), load_map(fresh / f"{name}.yaml")
    if old.shape != new.shape or not np.array_equal(old.occupied, new.occupied):
        problems.append(f"{name}: the occupancy grid differs")
    if (old.resolution, old.origin) != (new.resolution, new.origin):
        problems.append(f"{name}: resolution or origin differs")
    old_json = json.loads((shipped / f"{name}.json").read_text())
    new_json = json.loads((fresh / f"{name}.json").read_text())
    if old_json != new_json:
        keys = sorted(
            k for k in new_json.keys() | old_json.keys() if old_json.get(k) != new_json.get(k)
        )
        problems.append(f"{name}.json differs in {', '.join(keys)}")
    return problems


def draw(name: str, path: Path) -> None:
    """A picture of environment ``name``: walls, rooms, doors, task starts (green), goals (red)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plan = buildings.building(name)
    occ = rasterize(plan)
    w, h = plan.size
    small = max(w, h) <= 20
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=110)
    ax.imshow(~occ.occupied, origin="lower", cmap="gray", extent=(0, w, 0, h), vmin=0, vmax=1)
    for room in plan.rooms:
        ax.text(
            *room.rect.center,
            room.name,
            fontsize=6 if small else 3.2,
            ha="center",
            va="center",
            color="#3060a0",
        )
    doors = np.array([d.center for d in plan.doors])
    ax.scatter(
        doors[:, 0],
        doors[:, 1],
        s=14 if small else 5,
        marker="s",
        color="orange",
        label="doors",
        zorder=3,
    )
    for i, task in enumerate(buildings.tasks(name)):
        (x0, y0, _), (x1, y1, _) = task.start, task.goal
        ax.annotate(
            "",
            (x1, y1),
            (x0, y0),
            arrowprops={"arrowstyle": "->", "color": "#555555", "lw": 0.7, "ls": "--"},
        )
        ax.scatter([x0], [y0], s=30, color="green", zorder=4, label="start" if i == 0 else None)
        ax.scatter([x1], [y1], s=30, color="red", zorder=4, label="goal" if i == 0 else None)
        ax.text(x0, y0 + 0.02 * h, str(i), fontsize=7, color="green", ha="center")
        ax.text(x1, y1 + 0.02 * h, str(i), fontsize=7, color="red", ha="center")
    ax.set_title(
        f"{name.upper()}: {w:g} x {h:g} m, {len(plan.rooms)} rooms, {len(plan.doors)} doors",
        fontsize=9,
    )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=6, framealpha=0.9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder of the map files")
    parser.add_argument("--check", action="store_true", help="compare instead of writing")
    parser.add_argument("--pictures", type=Path, help="also draw PNG pictures into this folder")
    parser.add_argument(
        "--env",
        choices=buildings.ENVIRONMENT_NAMES,
        action="append",
        help="only these environments (default: all)",
    )
    args = parser.parse_args(argv)
    names = args.env or list(buildings.ENVIRONMENT_NAMES)
    for name in names:
        buildings.validate_tasks(name)
    if args.check:
        with tempfile.TemporaryDirectory() as tmp:
            problems = []
            for name in names:
                buildings.write_environment(name, tmp)
                problems += differences(name, args.out, Path(tmp))
        for problem in problems:
            print(problem, file=sys.stderr)
        print("shipped maps are up to date" if not problems else f"{len(problems)} difference(s)")
        return 1 if problems else 0
    for name in names:
        for path in buildings.write_environment(name, args.out):
            print(f"wrote {path}")
        if args.pictures:
            draw(name, args.pictures / f"{name}.png")
            print(f"wrote {args.pictures / f'{name}.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
