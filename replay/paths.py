"""Every Rerun entity path and MCAP topic of a sharp-mj recording, in one place.

The Rerun side follows one rule: what belongs to episode ``k`` lives under a path that names the
episode (``world/episodes/e0007/...``, ``plots/reward/e0007``), so episodes are distinguishable and
can be overlaid; static run-wide geometry lives under ``world/map`` and ``world/abstraction``, the
top-down 2D map under ``map``. The MCAP side has one JSON topic per event type (the canonical,
re-simulable log) plus Foxglove protobuf topics for viewing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

APPLICATION_ID: Final = "sharp-mj"
"""Rerun application id of every recording."""

METADATA_NAME: Final = "sharp_mj.run"
"""Name of the MCAP metadata record that holds the run's metadata."""

WORLD_XML: Final = "world.xml"
"""Name of the MCAP attachment that holds the compiled world's MJCF."""

FRAME: Final = "world"
"""Frame id of every Foxglove message."""


def episode_key(episode: int) -> str:
    """The path segment of episode ``episode`` (``e0007``)."""
    return f"e{episode:04d}"


@dataclass(frozen=True)
class EntityPaths:
    """Rerun entity paths.

    Attributes:
        world: Root of the 3D scene.
        map2d: Root of the top-down 2D map view (pixel coordinates of the occupancy image).
        plots: Root of the time-series plots.
        log: Root of the text logs.
        run: Run-level documents (metadata, summary).
    """

    world: str = "world"
    map2d: str = "map"
    plots: str = "plots"
    log: str = "log"
    run: str = "run"

    # -- static, run-wide ----------------------------------------------------------------------
    @property
    def obstacles(self) -> str:
        return f"{self.world}/map/obstacles"

    @property
    def floor(self) -> str:
        return f"{self.world}/map/floor"

    @property
    def rbvd_floor(self) -> str:
        """The RBVD colouring as a textured quad on the floor."""
        return f"{self.world}/abstraction/rbvd"

    @property
    def regions(self) -> str:
        """Critical-region centroids."""
        return f"{self.world}/abstraction/regions"

    @property
    def endpoints(self) -> str:
        """Option endpoints."""
        return f"{self.world}/abstraction/endpoints"

    def guide(self, option_id: str) -> str:
        """The latest guide of option ``option_id`` (static)."""
        return f"{self.world}/guides/{option_id}"

    @property
    def occupancy_image(self) -> str:
        return f"{self.map2d}/occupancy"

    @property
    def rbvd_image(self) -> str:
        return f"{self.map2d}/rbvd"

    @property
    def regions_2d(self) -> str:
        return f"{self.map2d}/regions"

    @property
    def plans(self) -> str:
        return f"{self.log}/plans"

    @property
    def metadata(self) -> str:
        return f"{self.run}/metadata"

    @property
    def summary(self) -> str:
        return f"{self.run}/summary"

    # -- per episode -----------------------------------------------------------------------------
    def episode(self, episode: int) -> str:
        return f"{self.world}/episodes/{episode_key(episode)}"

    def body(self, episode: int, body: str) -> str:
        """A robot body's pose (Transform3D) and its geometry."""
        return f"{self.episode(episode)}/{body}"

    def target(self, episode: int) -> str:
        """The noisy target handed to the controller."""
        return f"{self.episode(episode)}/target"

    def path(self, episode: int) -> str:
        """The whole base path of the episode (static line strip)."""
        return f"{self.episode(episode)}/path"

    def active_guide(self, episode: int) -> str:
        """The active option's guide, logged at every option switch."""
        return f"{self.episode(episode)}/guide"

    def path_2d(self, episode: int) -> str:
        return f"{self.map2d}/episodes/{episode_key(episode)}"

    def reward(self, episode: int) -> str:
        return f"{self.plots}/reward/{episode_key(episode)}"

    def distance(self, episode: int) -> str:
        return f"{self.plots}/distance_to_goal/{episode_key(episode)}"

    def option(self, episode: int) -> str:
        """The active option as an index into the run's option list (a step plot)."""
        return f"{self.plots}/option/{episode_key(episode)}"

    def option_id(self, episode: int) -> str:
        """The active option id as a string value per step."""
        return f"{self.episode(episode)}/option"

    def episode_log(self, episode: int) -> str:
        return f"{self.log}/episodes/{episode_key(episode)}"


PATHS: Final = EntityPaths()


class Topics:
    """MCAP topics. JSON topics hold the canonical log; the others use Foxglove schemas."""

    # JSON (jsonschema): everything needed to rebuild and re-simulate.
    SCENE: Final = "/scene"
    ABSTRACTION: Final = "/abstraction"
    EPISODE_START: Final = "/episode/start"
    STEP: Final = "/episode/step"
    OPTION: Final = "/episode/option"
    RECOVERY: Final = "/episode/recovery"
    EPISODE_END: Final = "/episode/end"
    PLAN: Final = "/plan"
    GUIDE: Final = "/guide"
    RUN_END: Final = "/run/end"
    # Foxglove protobuf: for viewing without custom code.
    MAP: Final = "/map"  # foxglove.Grid, occupancy 0 (free) / 100 (occupied)
    OBSTACLES: Final = "/map/obstacles"  # foxglove.SceneUpdate, cubes
    LABELS: Final = "/abstraction/labels"  # foxglove.Grid, int32 abstract-state ids
    REGIONS: Final = "/abstraction/regions"  # foxglove.SceneUpdate, spheres
    GUIDES: Final = "/guides"  # foxglove.SceneUpdate, line strips
    POSE: Final = "/robot/pose"  # foxglove.PoseInFrame, the robot base
    TF: Final = "/tf"  # foxglove.FrameTransforms, world -> every tracked body
