"""Generate the workspace critical-region data of the Fetch arm: 8-D OMPL plans in voxel scenes.

Training scenes come from :mod:`sharp_mj.environments.scenegen` (training seed block ``--seed``), validation
scenes from generator seeds ``1000..`` (outside every training block), and the test scenes are
M1 and M2 (evaluation only). Every scene is planned in a worker process and written as
``<out>/<split>/<scene>.npz``; scenes whose file already exists and loads are skipped, so an
interrupted run resumes where it stopped. The output is a function of the arguments.

    python tools/make_workspace_dataset.py --train 60 --val 8 --pairs 60
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from tqdm import tqdm  # noqa: E402

from sharp_mj.abstraction.training.workspace_dataset import load_sample  # noqa: E402
from sharp_mj.core.exceptions import MapError  # noqa: E402

DEFAULT_OUT = Path("data/workspace_regions")
VAL_SEED_BASE = 1000


def _job(split: str, key: int | str, n_pairs: int, out: Path) -> tuple[str, int, float]:
    from sharp_mj.abstraction.training.workspace_dataset import make_workspace_sample, save_sample
    from sharp_mj.core.world import build_world
    from sharp_mj.environments import scenegen, scenes
    from sharp_mj.robots_xml import get_robot

    if isinstance(key, str):
        scene, openings, seed = scenes.scene(key), scenes.openings(key), 0
    else:
        generated = scenegen.generate(key)
        scene, openings, seed = generated.scene, generated.openings, key
    world = build_world(get_robot("fetch"), scene)
    arrays, meta = make_workspace_sample(world, n_pairs=n_pairs, seed=seed, openings=openings)
    meta["split"] = split
    save_sample(out / split / f"{scene.name}.npz", arrays, meta)
    return scene.name, int(meta["n_paths"]), float(meta["time_s"])


def _done(path: Path, n_pairs: int) -> bool:
    if not path.is_file():
        return False
    try:
        return load_sample(path).meta.get("n_pairs") == n_pairs
    except MapError:
        return False


def main(argv: list[str] | None = None) -> int:
    from sharp_mj.environments import scenegen

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="data folder")
    parser.add_argument("--train", type=int, default=60, help="generated training scenes")
    parser.add_argument("--val", type=int, default=8, help="generated validation scenes")
    parser.add_argument("--no-test", action="store_true", help="skip M1 and M2")
    parser.add_argument("--pairs", type=int, default=60, help="start/goal pairs per scene")
    parser.add_argument("--seed", type=int, default=0, help="training seed block")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    args = parser.parse_args(argv)

    jobs: list[tuple[str, int | str, str]] = []
    if args.train:
        jobs += [
            ("train", s, f"gen_{s}") for s in scenegen.training_seeds(args.train, seed=args.seed)
        ]
    jobs += [("val", VAL_SEED_BASE + k, f"gen_{VAL_SEED_BASE + k}") for k in range(args.val)]
    if not args.no_test:
        jobs += [("test", name, name) for name in ("m1", "m2")]
    todo = [j for j in jobs if not _done(args.out / j[0] / f"{j[2]}.npz", args.pairs)]
    print(f"{len(jobs)} scenes, {len(jobs) - len(todo)} already done, {len(todo)} to plan")
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(_job, split, key, args.pairs, args.out) for split, key, _ in todo]
        for future in tqdm(as_completed(futures), total=len(futures), unit="scene"):
            name, n_paths, seconds = future.result()
            tqdm.write(f"{name}: {n_paths}/{args.pairs} paths in {seconds:.1f} s")
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
