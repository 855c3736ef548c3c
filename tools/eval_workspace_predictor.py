"""Score the Fetch arm's workspace critical-region predictor on held-out scenes, and describe the
abstractions it gives M1 and M2.

Voxel IoU, precision and recall at p >= 0.5 on reachable voxels against the opening label, per
split (``val``: generated scenes never trained on; ``test``: M1 and M2); then for M1 and M2 the
number of abstract states and neighbour pairs and, per task, the states of start and goal.

    python tools/eval_workspace_predictor.py --weights sharp_mj/weights/critical_regions_fetch.pt
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
from pathlib import Path

import numpy as np

from sharp_mj.abstraction.training.workspace_dataset import load_split
from sharp_mj.abstraction.workspace_abstraction import build_workspace_abstraction
from sharp_mj.abstraction.workspace_predictor import WorkspacePredictor, default_weights_path
from sharp_mj.environments import scenes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, default=default_weights_path())
    parser.add_argument("--data", type=Path, default=Path("data/workspace_regions"))
    args = parser.parse_args(argv)
    predictor = WorkspacePredictor.load(args.weights)
    print("| split | scenes | IoU | precision | recall | critical share |")
    print("|---|---|---|---|---|---|")
    for split in ("val", "test"):
        inter = union = predicted = labelled = reach = 0
        samples = load_split(args.data, split)
        for sample in samples:
            _, label, mask = sample.network_arrays()
            pred = predictor.predict(sample.occupied, sample.reachable) >= 0.5
            pred &= mask
            inter += int((pred & label).sum())
            union += int((pred | label).sum())
            predicted += int(pred.sum())
            labelled += int(label.sum())
            reach += int(mask.sum())
        print(
            f"| {split} | {len(samples)} | {inter / max(union, 1):.3f} | "
            f"{inter / max(predicted, 1):.3f} | {inter / max(labelled, 1):.3f} | "
            f"{labelled / max(reach, 1):.3f} |"
        )
    print()
    print("| scene | states | neighbour pairs | task: start state -> goal state |")
    print("|---|---|---|---|")
    for name in scenes.scene_names():
        a = build_workspace_abstraction(scene=name, weights=args.weights, use_cache=False)
        pairs = ", ".join(
            f"{k}: {a.alpha(t.start)} -> {a.alpha(t.goal)}"
            for k, t in enumerate(scenes.tasks(name))
        )
        print(f"| {name} | {a.n_states} | {len(a.neighbours)} | {pairs} |")
        print(f"<!-- {name} centroids: {np.round(a.centroids, 2).tolist()} -->")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
