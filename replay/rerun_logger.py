"""Rerun logging of sharp-mj data, shared by the live sink and ``sharp replay to-rrd``.

Static geometry is logged once (obstacles, the floor, the occupancy image, the RBVD colouring,
critical regions, option endpoints, guides). An episode is sent as columns when it ends, on two
timelines: ``step`` (state ``k`` is the state after ``k`` control steps, 0 is the start) and
``sim_time``. The noisy target of step ``k`` is logged at ``step = k``, where it was issued; the
reward and distance of step ``k`` at ``step = k + 1``, where they were measured. Each episode has
its own entity paths (see :mod:`sharp_mj.replay.paths`), so episodes can be told apart and
overlaid.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from sharp_mj.core.events import AbstractionDescribed, PlanComputed
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.replay.model import SceneModel, Shapes
from sharp_mj.replay.paths import PATHS, EntityPaths
from sharp_mj.replay.reader import EpisodeRecord

_TARGET_RGBA = (40, 200, 60, 255)
_PATH_RGBA = (230, 120, 30, 255)
_GUIDE_RGBA = (30, 150, 230, 255)
_LEVELS = {"reached_goal": "INFO", "timeout": "WARN"}


def _rgba8(colors: NDArray[np.float32]) -> NDArray[np.uint8]:
    return np.clip(np.round(np.asarray(colors) * 255), 0, 255).astype(np.uint8)


def palette(n: int) -> NDArray[np.uint8]:
    """``n`` distinct, deterministic RGB colours (golden-ratio hues)."""
    import colorsys

    hues = (np.arange(n) * 0.618033988749895) % 1.0
    rgb = [colorsys.hsv_to_rgb(h, 0.55, 0.95) for h in hues]
    return np.round(np.asarray(rgb).reshape(-1, 3) * 255).astype(np.uint8)


class RerunLogger:
    """Logs sharp-mj data to one :class:`rerun.RecordingStream`."""

    def __init__(self, rec: rr.RecordingStream, *, paths: EntityPaths = PATHS) -> None:
        self.rec = rec
        self.paths = paths
        self.scene: SceneModel | None = None
        self._shapes: dict[str, list[Shapes]] = {}
        self._map: OccupancyMap | None = None
        self._options: dict[str, int] = {}
        self._plans = 0

    # -- run-level -------------------------------------------------------------------------
    def log_metadata(self, run_id: str, metadata: Mapping[str, Any]) -> None:
        self.rec.send_recording_name(run_id)
        text = json.dumps(dict(metadata), indent=2, sort_keys=True, default=str)
        self.rec.log(
            self.paths.metadata, rr.TextDocument(text, media_type="text/plain"), static=True
        )

    def log_summary(self, summary: Mapping[str, Any]) -> None:
        text = json.dumps(dict(summary), indent=2, sort_keys=True, default=str)
        self.rec.log(
            self.paths.summary, rr.TextDocument(text, media_type="text/plain"), static=True
        )

    def log_scene(self, scene: SceneModel) -> None:
        self.scene = scene
        self._shapes = scene.shapes()
        self._map = scene.occupancy
        box = scene.obstacles()
        self.rec.log(
            self.paths.obstacles,
            rr.Boxes3D(
                half_sizes=box.sizes,
                centers=box.centers,
                quaternions=box.quaternions,
                colors=_rgba8(box.colors),
                fill_mode="solid",
            ),
            static=True,
        )
        xmin, xmax, ymin, ymax = scene.bounds()
        self.rec.log(
            self.paths.floor,
            rr.Boxes3D(
                half_sizes=[[(xmax - xmin) / 2, (ymax - ymin) / 2, 0.005]],
                centers=[[(xmin + xmax) / 2, (ymin + ymax) / 2, -0.005]],
                colors=[(210, 210, 200, 255)],
                fill_mode="solid",
            ),
            static=True,
        )
        if self._map is not None:
            image = np.where(self._map.occupied, 40, 235).astype(np.uint8)[::-1]
            self.rec.log(self.paths.occupancy_image, rr.Image(image, color_model="L"), static=True)

    def log_abstraction(self, a: AbstractionDescribed) -> None:
        labels = np.asarray(a.labels)
        h, w = labels.shape
        colors = palette(int(labels.max()) + 1 if labels.size and labels.max() >= 0 else 1)
        rgb = np.full((h, w, 3), 60, dtype=np.uint8)
        free = labels >= 0
        rgb[free] = colors[labels[free]]
        ox, oy = a.origin
        x1, y1 = ox + w * a.resolution, oy + h * a.resolution
        z = 0.004
        self.rec.log(
            self.paths.rbvd_floor,
            rr.Mesh3D(
                vertex_positions=[[ox, oy, z], [x1, oy, z], [x1, y1, z], [ox, y1, z]],
                triangle_indices=[[0, 1, 2], [0, 2, 3]],
                vertex_texcoords=[[0, 1], [1, 1], [1, 0], [0, 0]],
                albedo_texture=rgb[::-1],
            ),
            static=True,
        )
        segmentation: NDArray[np.uint32] = (labels + 1).astype(np.uint32)
        self.rec.log(
            self.paths.rbvd_image,
            rr.SegmentationImage(np.ascontiguousarray(segmentation[::-1]), opacity=0.5),
            static=True,
        )
        for path, points, color, radius in (
            (self.paths.regions, a.region_centroids, (220, 40, 40, 255), 0.15),
            (self.paths.endpoints, a.endpoints, (40, 180, 40, 255), 0.1),
        ):
            pts = np.asarray(points, dtype=float).reshape(-1, 2)
            xyz = np.column_stack([pts, np.full(len(pts), 0.05)])
            self.rec.log(path, rr.Points3D(xyz, radii=radius, colors=[color]), static=True)
        if self._map is not None:
            pts = np.asarray(a.region_centroids, dtype=float).reshape(-1, 2)
            self.rec.log(
                self.paths.regions_2d, rr.Points2D(self._pixels(pts), radii=3.0), static=True
            )

    def log_guide(self, option_id: str, points: NDArray[np.float64]) -> None:
        if self.scene is None or not len(points):
            return
        xyz = self.scene.guide_points(points)
        self.rec.log(
            self.paths.guide(option_id), rr.LineStrips3D([xyz], colors=[_GUIDE_RGBA]), static=True
        )

    def log_plan(self, plan: PlanComputed) -> None:
        self.rec.set_time("plan", sequence=self._plans)
        text = f"plan {self._plans}: {' -> '.join(plan.option_ids)} (cost {plan.cost:.3f})"
        self.rec.log(self.paths.plans, rr.TextLog(text, level="INFO"))
        self.rec.reset_time()
        self._plans += 1

    def _pixels(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """World ``(x, y)`` as pixel coordinates of the occupancy image (row 0 at the top)."""
        assert self._map is not None
        ox, oy = self._map.origin
        res, rows = self._map.resolution, self._map.shape[0]
        return np.column_stack([(xy[:, 0] - ox) / res, rows - (xy[:, 1] - oy) / res])

    def option_index(self, option_id: str | None) -> float:
        if option_id is None:
            return float("nan")
        return float(self._options.setdefault(option_id, len(self._options)))

    # -- episodes ----------------------------------------------------------------------------
    def log_episode(self, ep: EpisodeRecord, guides: Mapping[str, NDArray[np.float64]]) -> None:
        """Send one episode as columns (``ep.end`` may be ``None`` for a cut-off episode)."""
        k, steps, p = ep.episode, ep.steps, self.paths
        n = len(steps)
        state_steps = np.arange(n + 1)
        times = np.array([0.0] + [s.sim_time for s in steps])
        states = [
            rr.TimeColumn("step", sequence=state_steps),
            rr.TimeColumn("sim_time", duration=times),
        ]
        if self.scene is not None:
            qpos = np.array([ep.start.qpos] + [s.qpos for s in steps])
            pos, quat = self.scene.poses(qpos)
            for b, name in enumerate(self.scene.body_names):
                entity = p.body(k, name)
                self._log_shapes(entity, self._shapes.get(name, []))
                self.rec.send_columns(
                    entity,
                    indexes=states,
                    columns=rr.Transform3D.columns(translation=pos[:, b], quaternion=quat[:, b]),
                )
            self.rec.log(p.path(k), rr.LineStrips3D([pos[:, 0]], colors=[_PATH_RGBA]), static=True)
            if self._map is not None:
                self.rec.log(
                    p.path_2d(k),
                    rr.LineStrips2D([self._pixels(pos[:, 0, :2])], colors=[_PATH_RGBA]),
                    static=True,
                )
        if n:
            issued = [
                rr.TimeColumn("step", sequence=state_steps[:-1]),
                rr.TimeColumn("sim_time", duration=times[:-1]),
            ]
            after = [
                rr.TimeColumn("step", sequence=state_steps[1:]),
                rr.TimeColumn("sim_time", duration=times[1:]),
            ]
            if self.scene is not None:
                targets = self.scene.guide_points(np.array([s.target for s in steps]))
                self.rec.send_columns(
                    p.target(k), indexes=issued, columns=rr.Points3D.columns(positions=targets)
                )
                style = rr.Points3D.from_fields(colors=[_TARGET_RGBA], radii=[0.05])
                self.rec.log(p.target(k), style, static=True)
            options = np.array([self.option_index(s.option_id) for s in steps])
            self.rec.send_columns(
                p.option(k), indexes=issued, columns=rr.Scalars.columns(scalars=options)
            )
            rewards = np.array([s.reward for s in steps])
            self.rec.send_columns(
                p.reward(k), indexes=after, columns=rr.Scalars.columns(scalars=rewards)
            )
            distance = np.array([s.distance_to_goal for s in steps])
            self.rec.send_columns(
                p.distance(k), indexes=after, columns=rr.Scalars.columns(scalars=distance)
            )
        self._log_guides(ep, guides, times)
        self._log_text(ep, times)

    def _log_guides(
        self,
        ep: EpisodeRecord,
        guides: Mapping[str, NDArray[np.float64]],
        times: NDArray[np.float64],
    ) -> None:
        if self.scene is None:
            return
        switches = [(0, ep.start.option_id)] + [(s.step, s.option_id) for s in ep.switches]
        rows = [
            (step, guides[o])
            for step, o in switches
            if o is not None and o in guides and len(guides[o])
        ]
        if not rows:
            return
        strips = [self.scene.guide_points(g) for _, g in rows]
        at = np.array([min(step, len(times) - 1) for step, _ in rows])
        self.rec.send_columns(
            self.paths.active_guide(ep.episode),
            indexes=[
                rr.TimeColumn("step", sequence=at),
                rr.TimeColumn("sim_time", duration=times[at]),
            ],
            columns=rr.LineStrips3D.columns(
                strips=strips, colors=[_GUIDE_RGBA] * len(strips)
            ).partition([1] * len(strips)),
        )

    def _log_text(self, ep: EpisodeRecord, times: NDArray[np.float64]) -> None:
        s = ep.start
        option = f", option {s.option_id}" if s.option_id else ""
        rows: list[tuple[int, str, str]] = [
            (0, f"episode {s.episode} ({s.kind}) started{option}", "INFO")
        ]
        rows += [(w.step, f"option {w.previous} -> {w.option_id}", "DEBUG") for w in ep.switches]
        rows += [
            (
                r.step,
                f"recovery ({r.reason}) in state {r.state}: "
                + (" -> ".join(r.option_ids) if r.option_ids else "no plan"),
                "WARN",
            )
            for r in ep.recoveries
        ]
        rows.sort(key=lambda row: row[0])
        if ep.end is not None:
            e = ep.end
            rows.append(
                (
                    len(ep.steps),
                    f"episode {e.episode} ended: {e.status} after {e.steps} steps, return {e.total_reward:.3f}",
                    _LEVELS.get(e.status, "ERROR"),
                )
            )
        else:
            rows.append(
                (len(ep.steps), f"episode {s.episode} cut off after {len(ep.steps)} steps", "WARN")
            )
        at = np.array([min(r[0], len(times) - 1) for r in rows])
        self.rec.send_columns(
            self.paths.episode_log(s.episode),
            indexes=[
                rr.TimeColumn("step", sequence=at),
                rr.TimeColumn("sim_time", duration=times[at]),
            ],
            columns=rr.TextLog.columns(text=[r[1] for r in rows], level=[r[2] for r in rows]),
        )

    def _log_shapes(self, entity: str, shapes: Sequence[Shapes]) -> None:
        for sh in shapes:
            colors = _rgba8(sh.colors)
            if sh.kind == "box":
                arch: Any = rr.Boxes3D(
                    half_sizes=sh.sizes,
                    centers=sh.centers,
                    quaternions=sh.quaternions,
                    colors=colors,
                    fill_mode="solid",
                )
            elif sh.kind in ("sphere", "ellipsoid"):
                half = sh.sizes if sh.kind == "ellipsoid" else np.repeat(sh.sizes[:, :1], 3, axis=1)
                arch = rr.Ellipsoids3D(
                    half_sizes=half,
                    centers=sh.centers,
                    quaternions=sh.quaternions,
                    colors=colors,
                    fill_mode="solid",
                )
            elif sh.kind == "cylinder":
                arch = rr.Cylinders3D(
                    lengths=2 * sh.sizes[:, 1],
                    radii=sh.sizes[:, 0],
                    centers=sh.centers,
                    quaternions=sh.quaternions,
                    colors=colors,
                    fill_mode="solid",
                )
            else:  # capsule: Rerun puts one end cap centre at the translation, the axis along +z
                base = sh.centers - _rotate(
                    sh.quaternions, np.column_stack([np.zeros((len(sh.sizes), 2)), sh.sizes[:, 1]])
                )
                arch = rr.Capsules3D(
                    lengths=2 * sh.sizes[:, 1],
                    radii=sh.sizes[:, 0],
                    translations=base,
                    quaternions=sh.quaternions,
                    colors=colors,
                    fill_mode="solid",
                )
            self.rec.log(f"{entity}/{sh.kind}", arch, static=True)


def _rotate(quat_xyzw: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotate the rows of ``v`` by the quaternions ``(x, y, z, w)``."""
    q, w = quat_xyzw[:, :3], quat_xyzw[:, 3:]
    t = 2 * np.cross(q, v)
    return v + w * t + np.cross(q, t)
