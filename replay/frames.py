"""``sharp replay frames``: offscreen PNG frames (and an MP4 where possible) of a recorded episode.

Rendering is headless: set ``MUJOCO_GL=egl`` or ``osmesa`` (sharp-mj picks EGL when nothing is set
and there is no display). Frames use the world's ``top`` camera or a camera tracking the robot's
root body, and mark the noisy target with a green sphere. An MP4 is written only when
``imageio-ffmpeg`` is installed.
"""

from __future__ import annotations

import importlib.util
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.exceptions import RecordingError
from sharp_mj.replay.convert import scene_model
from sharp_mj.replay.model import SceneModel
from sharp_mj.replay.reader import EpisodeRecord, Recording, read_recording

CAMERAS = ("top", "track")
_MARK_HEIGHT = 0.4  # [m] target marker height for planar robots, above the robot


@dataclass(frozen=True)
class FramesResult:
    """What :func:`render_frames` wrote.

    Attributes:
        frames: The PNG files, in order.
        video: The MP4 file, or ``None`` without imageio-ffmpeg.
        seconds: Wall time in [s].
    """

    frames: tuple[Path, ...]
    video: Path | None
    seconds: float


def _scene(recording: Recording, episode: EpisodeRecord) -> SceneModel:
    scene = scene_model(recording)
    if scene is not None:
        return scene
    from sharp_mj import tasks

    d = dict(episode.start.environment)
    try:
        env = tasks.load(d["robot"], d["env"], task_kwargs=d.get("task_kwargs", {}))
    except Exception as exc:
        raise RecordingError(
            f"{recording.path}: no world stored and none rebuilt ({exc})"
        ) from None
    return SceneModel.from_world(env.physics.world)


def _camera(scene: SceneModel, name: str) -> mujoco.MjvCamera | str:
    if name not in CAMERAS:
        raise RecordingError(f"unknown camera {name!r}; choose one of: {', '.join(CAMERAS)}")
    if name == "top":
        if mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_CAMERA, "top") < 0:
            raise RecordingError("the recorded world has no 'top' camera; use --camera track")
        return "top"
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = int(scene.model.body(scene.robot.root_body).id)
    cam.distance = 4.0 if scene.robot.kind == "planar" else 2.5
    cam.elevation = -50.0
    cam.azimuth = 90.0
    return cam


def _mark(renderer: mujoco.Renderer, point: NDArray[np.float64]) -> None:
    scn = renderer.scene
    if scn.ngeom >= scn.maxgeom:
        return
    mujoco.mjv_initGeom(
        scn.geoms[scn.ngeom],
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([0.06, 0.06, 0.06]),
        np.asarray(point, dtype=float),
        np.eye(3).ravel(),
        np.array([0.1, 0.8, 0.2, 0.9], dtype=np.float32),
    )
    scn.ngeom += 1


def render_frames(
    recording: Recording | str | Path,
    out_dir: str | Path,
    *,
    episode: int | None = None,
    camera: str = "top",
    width: int = 480,
    height: int = 360,
    every: int = 1,
) -> FramesResult:
    """Render the states of one episode (default: the first) to ``out_dir/frame_00000.png`` ...

    Args:
        recording: A recording or the path of its MCAP file.
        out_dir: Folder for the frames (created if missing).
        episode: The episode (run index); default the first recorded one.
        camera: ``"top"`` (the world's camera) or ``"track"`` (follows the robot).
        width: Frame width in [px].
        height: Frame height in [px].
        every: Render every ``every``-th state.
    """
    import imageio.v3 as iio

    rec = recording if isinstance(recording, Recording) else read_recording(recording)
    if not rec.episodes:
        raise RecordingError(f"{rec.path} has no recorded episodes to render")
    if every < 1 or width < 16 or height < 16:
        raise RecordingError("need every >= 1 and a frame of at least 16 x 16 pixels")
    ep = rec.episode(episode) if episode is not None else rec.episodes[0]
    scene = _scene(rec, ep)
    model = scene.model
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    cam = _camera(scene, camera)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    qpos = [ep.start.qpos] + [s.qpos for s in ep.steps]
    targets = [s.target for s in ep.steps] + [ep.steps[-1].target if ep.steps else None]
    data = mujoco.MjData(model)
    t0 = time.perf_counter()
    files: list[Path] = []
    images: list[NDArray[np.uint8]] = []
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:  # no GL backend
        raise RecordingError(
            f"offscreen rendering failed ({exc}); set MUJOCO_GL=egl or osmesa"
        ) from None
    try:
        for k in range(0, len(qpos), every):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            target = targets[k]
            if target is not None:
                _mark(renderer, scene.guide_points(target, height=_MARK_HEIGHT)[0])
            image = renderer.render()
            path = out / f"frame_{k:05d}.png"
            iio.imwrite(path, image)
            files.append(path)
            images.append(image)
    finally:
        renderer.close()
    video = None
    if importlib.util.find_spec("imageio_ffmpeg") is not None and images:
        video = out / f"episode_{ep.episode:04d}.mp4"
        fps = max(1.0, 1.0 / (scene.robot.control_period * every))
        iio.imwrite(video, np.stack(images), fps=fps)
    return FramesResult(tuple(files), video, time.perf_counter() - t0)
