"""``sharp replay info | verify | to-rrd | frames``: inspect, check, convert and render recordings.

Exit codes: 0 success; 1 ``verify`` found a divergence; 2 bad input (missing, non-MCAP, truncated
or corrupted file, unknown episode). ``info`` on a truncated file still prints everything readable
before it exits with 2.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from typing import Any

from sharp_mj.core.exceptions import RecordingError


def describe(rec: Any) -> str:
    """A human-readable summary of a :class:`~sharp_mj.replay.reader.Recording`."""
    meta = rec.metadata
    lines = [f"file:     {rec.path} ({'complete' if rec.complete else rec.problem})"]
    if rec.run is not None:
        lines.append(f"run:      {rec.run.run_id}")
    robot = meta.get("robot") or (rec.scene.robot if rec.scene else "?")
    lines.append(f"robot:    {robot}")
    map_info = meta.get("map") or {}
    env = meta.get("env", rec.scene.name if rec.scene else "?")
    lines.append(f"map:      {env}" + (f" (sha256 {map_info['sha256'][:12]})" if map_info else ""))
    if meta.get("task_kwargs"):
        lines.append(f"task:     {json.dumps(meta['task_kwargs'], sort_keys=True)}")
    noise = meta.get("noise") or {}
    if noise:
        lines.append(f"noise:    {noise.get('model')}, delta {noise.get('delta')}")
    seeds = meta.get("seeds") or {}
    if seeds:
        rule = (seeds.get("layout") or {}).get("rule", "")
        lines.append(f"seeds:    root {seeds.get('root_seed')}; {rule}")
    code = meta.get("code") or {}
    if code:
        lines.append(
            f"code:     sharp_mj {code.get('sharp_mj')} ({code.get('git') or 'no git'}), mujoco {code.get('mujoco')}"
        )
    if meta.get("mjcf_sha256"):
        lines.append(f"mjcf:     sha256 {meta['mjcf_sha256'][:12]}")
    kinds = Counter(e.start.kind for e in rec.episodes)
    done = sum(e.complete for e in rec.episodes)
    lines.append(
        f"episodes: {len(rec.episodes)} ({done} complete; "
        + ", ".join(f"{n} {k}" for k, n in sorted(kinds.items()))
        + f"), {rec.steps} steps"
    )
    if rec.episodes:
        lines.append(
            f"  {'#':>5}  {'kind':10}  {'steps':>5}  {'outcome':14}  {'return':>7}  options"
        )
    for e in rec.episodes:
        outcome = e.end.status if e.end else "(cut off)"
        ret = f"{e.end.total_reward:7.3f}" if e.end else f"{sum(s.reward for s in e.steps):7.3f}"
        opts = ", ".join(e.options) or "-"
        lines.append(
            f"  {e.episode:>5}  {e.start.kind:10}  {len(e.steps):>5}  {outcome:14}  {ret}  {opts}"
        )
        for r in e.recoveries:
            plan = " -> ".join(r.option_ids) if r.option_ids else "no plan"
            lines.append(
                f"  {'':>5}  recovery after step {r.step} ({r.reason}, state {r.state}): {plan}"
            )
    recovered = sum(len(e.recoveries) for e in rec.episodes)
    if recovered:
        lines.append(
            f"recoveries: {recovered} in {sum(bool(e.recoveries) for e in rec.episodes)} episodes"
        )
    options = sorted({o for e in rec.episodes for o in e.options})
    lines.append(f"options:  {', '.join(options) or '-'}")
    lines.append(
        f"plans:    {len(rec.plans)}; guides: {len(rec.guides)}; abstraction: {'yes' if rec.abstraction else 'no'}"
    )
    if rec.run_end is not None:
        lines.append(
            f"run end:  {json.dumps(dict(rec.run_end.summary), sort_keys=True, default=str)}"
        )
    else:
        lines.append("run end:  (missing: the run did not finish)")
    return "\n".join(lines)


def _info(args: argparse.Namespace) -> int:
    from sharp_mj.replay.reader import read_recording

    rec = read_recording(args.file)
    print(describe(rec))
    if not rec.complete:
        raise RecordingError(f"{rec.path} is {rec.problem}")
    return 0


def _verify(args: argparse.Namespace) -> int:
    from sharp_mj.replay.verify import verify_recording

    report = verify_recording(args.file, episode=args.episode, tolerance=args.tolerance)
    for note in report.notes:
        print(f"note: {note}")
    for check in report.episodes:
        status = "ok" if check.passed else f"DIVERGED: {check.divergence}"
        print(
            f"episode {check.episode}: {check.steps_checked}/{check.steps_recorded} steps {status}"
        )
    verdict = "passed" if report.passed else "FAILED"
    print(
        f"verify {verdict}: {report.steps_checked} steps in {report.seconds:.3f} s "
        f"({report.steps_per_second:.0f} steps/s)"
    )
    return 0 if report.passed else 1


def _to_rrd(args: argparse.Namespace) -> int:
    from sharp_mj.replay.convert import to_rrd
    from sharp_mj.replay.reader import read_recording

    rec = read_recording(args.file)
    out = to_rrd(rec, args.output)
    print(f"wrote {out} ({len(rec.episodes)} episodes, {rec.steps} steps)")
    if not rec.complete:
        raise RecordingError(f"{rec.path} is {rec.problem}; converted what is readable")
    return 0


def _frames(args: argparse.Namespace) -> int:
    from sharp_mj.replay.frames import render_frames

    result = render_frames(
        args.file,
        args.output,
        episode=args.episode,
        camera=args.camera,
        width=args.width,
        height=args.height,
        every=args.every,
    )
    print(f"wrote {len(result.frames)} frames to {args.output} in {result.seconds:.2f} s")
    print(f"wrote {result.video}" if result.video else "no MP4 (imageio-ffmpeg is not installed)")
    return 0


def register(subparsers: Any) -> None:
    """Add ``replay`` and its subcommands to the ``sharp`` parser."""
    replay = subparsers.add_parser("replay", help="inspect, verify, convert and render recordings")
    sub = replay.add_subparsers(dest="replay_command", required=True)

    info = sub.add_parser("info", help="robot, map, episodes, outcomes; complete or truncated")
    info.add_argument("file", help="a recording (.mcap)")
    info.set_defaults(func=_info)

    verify = sub.add_parser("verify", help="re-simulate and compare step by step")
    verify.add_argument("file", help="a recording (.mcap)")
    verify.add_argument("--episode", type=int, default=None, help="only this episode")
    verify.add_argument(
        "--tolerance", type=float, default=0.0, help="accepted |difference| (0: bit-exact)"
    )
    verify.set_defaults(func=_verify)

    rrd = sub.add_parser("to-rrd", help="convert to a Rerun .rrd with the default blueprint")
    rrd.add_argument("file", help="a recording (.mcap)")
    rrd.add_argument("-o", "--output", required=True, help="the .rrd file to write")
    rrd.set_defaults(func=_to_rrd)

    frames = sub.add_parser("frames", help="render PNG frames offscreen (MP4 with imageio-ffmpeg)")
    frames.add_argument("file", help="a recording (.mcap)")
    frames.add_argument("-o", "--output", required=True, help="folder for the frames")
    frames.add_argument("--episode", type=int, default=None, help="episode (default: the first)")
    frames.add_argument("--camera", default="top", choices=("top", "track"))
    frames.add_argument("--width", type=int, default=480)
    frames.add_argument("--height", type=int, default=360)
    frames.add_argument("--every", type=int, default=1, help="render every N-th state")
    frames.set_defaults(func=_frames)
