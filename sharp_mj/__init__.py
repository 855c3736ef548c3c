"""sharp-mj: SHARP, a hierarchical planner for robot motion planning under uncertainty, on MuJoCo.

The public API, one name per job::

    import sharp_mj

    env = sharp_mj.load("husky", "s1", task_kwargs={"task_id": 0})     # a dm_control task
    result = sharp_mj.Solver(env, sharp_mj.SolveSettings(budget_s=600)).solve()

The stages live in subpackages that import only from the stages below them: ``core``,
``environments``, ``motion``, ``tasks``, ``replay``, ``abstraction``, ``options``, ``learning``,
``planning``, ``baselines``, ``bench``, ``cli``. Names from the higher stages are loaded on first
use, so that ``import sharp_mj`` stays cheap.
"""

from sharp_mj.core import numerics

numerics.apply()  # before numpy, scipy and torch are loaded: their kernels are chosen then

import importlib  # noqa: E402
from typing import TYPE_CHECKING, Any  # noqa: E402

from sharp_mj import _gl  # noqa: E402, F401  (must run before mujoco / dm_control are imported)
from sharp_mj.core.exceptions import (  # noqa: E402
    ArgumentError,
    DuplicateNameError,
    InvalidActionError,
    LibraryError,
    MapError,
    ModelError,
    PathError,
    PlanningError,
    RecordingError,
    SharpError,
    TaskError,
    UnknownNameError,
    WeightsError,
)
from sharp_mj.core.maps import OccupancyMap, load_map, save_map  # noqa: E402
from sharp_mj.core.seeding import STREAMS, EpisodeSeeds  # noqa: E402
from sharp_mj.core.version import __version__  # noqa: E402

# name -> the module that defines it, imported when the name is first asked for
_LAZY = {
    "load": "sharp_mj.tasks",
    "make_gym_env": "sharp_mj.tasks.gym",
    "build_abstraction": "sharp_mj.abstraction.planar",
    "build_workspace_abstraction": "sharp_mj.abstraction.workspace_abstraction",
    "Solver": "sharp_mj.planning.solver",
    "SolveSettings": "sharp_mj.planning.settings",
    "SolveResult": "sharp_mj.planning.result",
    "solve": "sharp_mj.baselines.methods",
    "METHODS": "sharp_mj.baselines.methods",
}

if TYPE_CHECKING:
    from sharp_mj.abstraction.planar import build_abstraction
    from sharp_mj.abstraction.workspace_abstraction import build_workspace_abstraction
    from sharp_mj.baselines.methods import METHODS, solve
    from sharp_mj.planning.result import SolveResult
    from sharp_mj.planning.settings import SolveSettings
    from sharp_mj.planning.solver import Solver
    from sharp_mj.tasks import load
    from sharp_mj.tasks.gym import make_gym_env


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sharp_mj' has no attribute {name!r}")


__all__ = [
    "METHODS",
    "STREAMS",
    "ArgumentError",
    "DuplicateNameError",
    "EpisodeSeeds",
    "InvalidActionError",
    "LibraryError",
    "MapError",
    "ModelError",
    "OccupancyMap",
    "PathError",
    "PlanningError",
    "RecordingError",
    "SharpError",
    "SolveResult",
    "SolveSettings",
    "Solver",
    "TaskError",
    "UnknownNameError",
    "WeightsError",
    "__version__",
    "build_abstraction",
    "build_workspace_abstraction",
    "load",
    "load_map",
    "make_gym_env",
    "numerics",
    "save_map",
    "solve",
]
