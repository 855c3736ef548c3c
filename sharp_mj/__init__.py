"""sharp-mj: SHARP, a hierarchical planner for robot motion planning under uncertainty, on MuJoCo."""

from sharp_mj.core import numerics

numerics.apply()  # before numpy, scipy and torch are loaded: their kernels are chosen then

from sharp_mj import _gl  # noqa: E402, F401  (must run before mujoco / dm_control are imported)
from sharp_mj.core.exceptions import (  # noqa: E402
    DuplicateNameError,
    InvalidActionError,
    LibraryError,
    MapError,
    ModelError,
    PlanningError,
    RecordingError,
    SharpError,
    TaskError,
    UnknownNameError,
    WeightsError,
)
from sharp_mj.core.maps import OccupancyMap, load_map, save_map  # noqa: E402
from sharp_mj.core.seeding import STREAMS, EpisodeSeeds  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "STREAMS",
    "DuplicateNameError",
    "EpisodeSeeds",
    "InvalidActionError",
    "LibraryError",
    "MapError",
    "ModelError",
    "OccupancyMap",
    "PlanningError",
    "RecordingError",
    "SharpError",
    "TaskError",
    "UnknownNameError",
    "WeightsError",
    "__version__",
    "load_map",
    "numerics",
    "save_map",
]
