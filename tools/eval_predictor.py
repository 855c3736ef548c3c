"""Score the critical-region predictor: door recall, pixel IoU, abstract states per room.

Runs the shipped (or given) weights on held-out generated maps (``test`` split, never used in
training or validation) and on the buildings S1, S2, L1, L2, L3 with their known doors, builds
each abstraction for the robot (Husky by default) and prints the figures of
:mod:`sharp_mj.abstraction.training.metrics`, per map and pooled.

    python tools/eval_predictor.py                    # test split and buildings
    python tools/eval_predictor.py --sweep            # threshold / min-cells table on ``val``
    python tools/eval_predictor.py --rules            # the labelling rules themselves as regions
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "2")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from sharp_mj.abstraction.critical_regions import DEFAULT_MIN_CELLS, DEFAULT_THRESHOLD  # noqa: E402
from sharp_mj.abstraction.planar import abstract_from_probability  # noqa: E402
from sharp_mj.abstraction.predictor import (  # noqa: E402
    CriticalRegionPredictor,
    default_weights_path,
    resample,
    scale_factor,
)
from sharp_mj.abstraction.training.dataset import RULES, MapSample, load_split  # noqa: E402
from sharp_mj.abstraction.training.metrics import MapMetrics, iou_counts, map_metrics, summarize  # noqa: E402
from sharp_mj.core.maps import OccupancyMap  # noqa: E402
from sharp_mj.core.robot import Robot  # noqa: E402
from sharp_mj.robots_xml import get_robot  # noqa: E402

DEFAULT_DATA = Path("data/critical_regions")


def predict(predictor: CriticalRegionPredictor, sample: MapSample) -> NDArray[np.float32]:
    """Probability on the predictor's grid (0.2 m) for a stored map."""
    return predictor.predict_grid(resample(sample.occupied, scale_factor(sample.resolution)))


def score(
    sample: MapSample,
    coarse_prob: NDArray[np.floating] | None,
    robot: Robot,
    *,
    threshold: float,
    min_cells: int,
    rule: str = "sharp",
    regions_from_rule: bool = False,
) -> MapMetrics:
    """Metrics of one map, for a prediction or (``regions_from_rule``) for the label itself."""
    occ = OccupancyMap(sample.occupied, sample.resolution, name=sample.map_id)
    factor = scale_factor(sample.resolution)
    iou = (-1, -1)
    if regions_from_rule:
        probability = sample.fine_label(rule).astype(np.float32)
    else:
        assert coarse_prob is not None
        fine = np.repeat(np.repeat(coarse_prob, factor, axis=0), factor, axis=1)
        probability = np.where(occ.occupied, 0.0, fine[: occ.shape[0], : occ.shape[1]])
        if int(sample.meta.get("n_paths", 0)) > 0:
            _, label, free = sample.network_arrays(rule)
            iou = iou_counts(coarse_prob >= threshold, label, free)
    abstraction = abstract_from_probability(
        occ, probability, robot, threshold=threshold, min_cells=min_cells
    )
    return map_metrics(
        sample.map_id,
        region_labels=abstraction.region_labels,
        centroids=abstraction.centroids,
        synthetic=abstraction.synthetic,
        doors=sample.doors,
        rooms=sample.room_rects,
        resolution=sample.resolution,
        iou=iou,
    )


def _row(name: str, s: dict[str, float]) -> str:
    return (
        f"| {name} | {s['maps']} | {s['doors']} | {s['door_recall']:.2f} | {s['pixel_iou']:.2f} | "
        f"{s['rooms']} | {s['room_fraction']:.2f} | {s['room_centroid_fraction']:.2f} | "
        f"{s['states_per_room']:.2f} | {s['states']} ({s['synthetic']}) |"
    )


HEADER = (
    "| maps | n | doors | door recall | pixel IoU | rooms | rooms with a state | "
    "rooms with a centroid | states per room | states (synthetic) |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--weights", type=Path, default=None, help="default: the shipped weights")
    parser.add_argument("--robot", default="husky")
    parser.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD)
    parser.add_argument("--min-cells", type=int, default=DEFAULT_MIN_CELLS)
    parser.add_argument("--sweep", action="store_true", help="threshold/min-cells table on val")
    parser.add_argument("--rules", action="store_true", help="score the labelling rules")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = parser.parse_args(argv)
    torch.set_num_threads(2)
    robot = get_robot(args.robot)
    out: dict[str, Any] = {"threshold": args.threshold, "min_cells": args.min_cells}

    if args.rules:
        print("Labelling rules scored as if they were predictions (regions = the label):")
        print(HEADER)
        for split in ("val", "test", "buildings"):
            samples = load_split(args.data, split)
            for rule in RULES:
                rows = [
                    score(s, None, robot, threshold=0.5, min_cells=args.min_cells, rule=rule,
                          regions_from_rule=True)
                    for s in samples
                ]  # fmt: skip
                summary = summarize(rows)
                out[f"rule_{rule}_{split}"] = summary
                print(_row(f"{split}, rule {rule}", summary))
    weights = args.weights or default_weights_path()
    predictor = CriticalRegionPredictor.load(weights)
    out["weights"] = str(weights)
    if args.sweep:
        samples = load_split(args.data, "val")
        probs = [predict(predictor, s) for s in samples]
        print("Validation maps, by threshold and least region size [cells of 0.1 m]:")
        print(HEADER.replace("| maps |", "| threshold, min cells |"))
        for threshold in (0.3, 0.4, 0.5, 0.6, 0.7):
            for min_cells in (12, 48, 96, 144):
                rows = [
                    score(s, p, robot, threshold=threshold, min_cells=min_cells)
                    for s, p in zip(samples, probs, strict=True)
                ]
                summary = summarize(rows)
                out[f"sweep_{threshold}_{min_cells}"] = summary
                print(_row(f"{threshold}, {min_cells}", summary))
    print(f"\nWeights {weights}; threshold {args.threshold}, min cells {args.min_cells}")
    print(HEADER)
    for split in ("test", "buildings"):
        samples = load_split(args.data, split)
        t0 = time.perf_counter()
        rows = [
            score(s, predict(predictor, s), robot, threshold=args.threshold,
                  min_cells=args.min_cells)
            for s in samples
        ]  # fmt: skip
        summary = summarize(rows)
        out[split] = summary
        out[f"{split}_maps"] = {
            m.map_id: {**{k: v for k, v in m.__dict__.items()}, "door_recall": m.door_recall,
                       "room_fraction": m.room_fraction, "iou": m.iou}
            for m in rows
        }  # fmt: skip
        print(_row(f"{split} ({time.perf_counter() - t0:.0f} s)", summary))
        if split == "buildings":
            for m in rows:
                print(_row(m.map_id, summarize([m])))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1, default=float))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
