"""Time and memory of each stage of the learned abstraction on a 15 m and a 75 m map.

Stages, in the order :func:`sharp_mj.abstraction.planar.abstract_from_probability` runs them:
prediction (resampling, features, UNet, upsampling), critical regions (clearance, robot space,
threshold and components), the geodesic RBVD (graph, Dijkstra, filling the free cells) and the
option endpoints (region centroids and interface points). Each stage is run ``--repeat`` times;
the median time and the largest ``tracemalloc`` peak (numpy and Python allocations; PyTorch's own
buffers are not traced) are printed, with the process's peak resident memory at the end.

    python tools/bench_abstraction.py --maps s1 l1
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import os
import resource
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "2")

import torch  # noqa: E402
from scipy import ndimage  # noqa: E402

from sharp_mj.abstraction.critical_regions import (  # noqa: E402
    DEFAULT_MIN_CELLS,
    DEFAULT_THRESHOLD,
    extract_regions,
    region_centroids,
)
from sharp_mj.abstraction.planar import PLACEMENT_MARGIN, _fill_free_cells  # noqa: E402
from sharp_mj.abstraction.predictor import CriticalRegionPredictor, default_weights_path  # noqa: E402
from sharp_mj.abstraction.rbvd import best_border_cells, build_rbvd  # noqa: E402
from sharp_mj.environments.buildings import building  # noqa: E402
from sharp_mj.environments.floorplan import rasterize  # noqa: E402
from sharp_mj.robots_xml import get_robot  # noqa: E402


def measure(fn: Callable[[], Any], repeat: int) -> tuple[Any, float, float]:
    """``(result, median seconds, peak traced MiB)`` of ``fn`` run ``repeat`` times."""
    times, peaks, result = [], [], None
    for _ in range(repeat):
        tracemalloc.start()
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
        peaks.append(tracemalloc.get_traced_memory()[1] / 2**20)
        tracemalloc.stop()
    return result, statistics.median(times), max(peaks)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["s1", "l1"])
    parser.add_argument("--robot", default="husky")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    robot = get_robot(args.robot)
    assert robot.footprint is not None
    inscribed = robot.footprint.inscribed_radius
    t0 = time.perf_counter()
    predictor = CriticalRegionPredictor.load(default_weights_path())
    print(f"weights loaded in {time.perf_counter() - t0:.2f} s; torch threads {args.threads}; "
          f"load average {os.getloadavg()[0]:.1f}")  # fmt: skip
    print("| map | cells | stage | time [s] | peak traced memory [MiB] |")
    print("|---|---|---|---|---|")
    for name in args.maps:
        occ = rasterize(building(name))
        res = occ.resolution
        stages: dict[str, tuple[float, float]] = {}
        prob, t, m = measure(lambda occ=occ: predictor.predict(occ), args.repeat)
        stages["prediction"] = (t, m)

        def regions(occ=occ, prob=prob, res=res):  # type: ignore[no-untyped-def]
            clearance = ndimage.distance_transform_edt(occ.free) * res
            space = clearance >= inscribed
            return (
                clearance,
                space,
                extract_regions(
                    prob, space, threshold=DEFAULT_THRESHOLD, min_cells=DEFAULT_MIN_CELLS
                ),
            )

        (clearance, space, labels), t, m = measure(regions, args.repeat)
        stages["critical regions"] = (t, m)

        def rbvd(occ=occ, space=space, labels=labels, res=res):  # type: ignore[no-untyped-def]
            diagram = build_rbvd(space, labels, spacing=res)
            return diagram, _fill_free_cells(diagram, occ.free)

        (diagram, _), t, m = measure(rbvd, args.repeat)
        stages["RBVD"] = (t, m)

        def endpoints(diagram=diagram, clearance=clearance):  # type: ignore[no-untyped-def]
            placeable = clearance >= inscribed + PLACEMENT_MARGIN
            centroids = region_centroids(diagram.region_labels, placeable, fallback=diagram.labels)
            return centroids, best_border_cells(diagram.labels, clearance)

        (centroids, interfaces), t, m = measure(endpoints, args.repeat)
        stages["option endpoints"] = (t, m)
        total = sum(t for t, _ in stages.values())
        cells = f"{occ.shape[0]} x {occ.shape[1]}"
        for stage, (t, m) in stages.items():
            print(f"| {name} | {cells} | {stage} | {t:.3f} | {m:.0f} |")
        print(
            f"| {name} | {cells} | **total** ({diagram.n_states} states, "
            f"{len(diagram.neighbours)} neighbour pairs, {len(centroids)} centroids, "
            f"{len(interfaces)} interfaces) | **{total:.2f}** | "
            f"{max(m for _, m in stages.values()):.0f} |"
        )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\npeak resident memory of the process: {rss:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
