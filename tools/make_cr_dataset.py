"""Generate the critical-region training data: OMPL plans on generated floor plans and buildings.

Every map is planned independently in a pool of worker processes and written as
``<out>/<split>/<map_id>.npz``; maps whose file already exists and loads are skipped, so an
interrupted run resumes where it stopped. ``manifest.json`` is rebuilt at the end. The output is
a function of the arguments only (map seeds, pair seeds and OMPL seeds derive from them).

    python tools/make_cr_dataset.py --train 120 --val 16 --test 16 --buildings
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from tqdm import tqdm  # noqa: E402

from sharp_mj.abstraction.training.dataset import (  # noqa: E402
    MapSpec,
    load_sample,
    make_sample,
    map_specs,
    save_sample,
    write_manifest,
)
from sharp_mj.core.exceptions import MapError  # noqa: E402

DEFAULT_OUT = Path("data/critical_regions")


def _target(out: Path, spec: MapSpec) -> Path:
    return out / spec.split / f"{spec.map_id}.npz"


def _done(out: Path, spec: MapSpec) -> bool:
    path = _target(out, spec)
    if not path.is_file():
        return False
    try:
        return load_sample(path).meta.get("n_pairs") == spec.n_pairs
    except MapError:
        return False


def _run(out: Path, spec: MapSpec) -> tuple[str, int, float]:
    arrays, meta = make_sample(spec)
    save_sample(_target(out, spec), arrays, meta)
    return spec.map_id, int(meta["n_paths"]), float(meta["plan_time_s"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="data folder")
    parser.add_argument("--train", type=int, default=120, help="generated training maps")
    parser.add_argument("--val", type=int, default=16, help="generated validation maps")
    parser.add_argument("--test", type=int, default=16, help="generated held-out test maps")
    parser.add_argument("--buildings", action="store_true", help="also S1, S2, L1, L2, L3")
    parser.add_argument("--pairs", type=int, default=300, help="start/goal pairs per map")
    parser.add_argument(
        "--seed", type=int, default=0, help="master seed s: the splits use 10s, 10s+1, 10s+2"
    )
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    args = parser.parse_args(argv)

    specs: list[MapSpec] = []
    for split, n in (("train", args.train), ("val", args.val), ("test", args.test)):
        if n > 0:
            seed = 10 * args.seed + ("train", "val", "test").index(split)
            specs += map_specs(split, n, n_pairs=args.pairs, seed=seed)
    if args.buildings:
        specs += map_specs("buildings", 5, n_pairs=args.pairs)
    todo = [s for s in specs if not _done(args.out, s)]
    print(f"{len(specs)} maps, {len(specs) - len(todo)} already done, {len(todo)} to plan")
    t0 = time.perf_counter()
    # Largest maps first, so the pool does not wait on one long map at the end.
    todo.sort(key=lambda s: (s.split != "buildings", s.map_id))
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        futures = [pool.submit(_run, args.out, s) for s in todo]
        with tqdm(total=len(futures), unit="map") as bar:
            for future in as_completed(futures):
                map_id, n_paths, seconds = future.result()
                bar.set_postfix_str(f"{map_id}: {n_paths} paths in {seconds:.0f} s")
                bar.update()
    manifest = write_manifest(args.out)
    print(
        f"wrote {args.out / 'manifest.json'}: {len(manifest['samples'])} maps; "
        f"this run {time.perf_counter() - t0:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
