"""Ray, for the parts that fan out: benchmark runs and the options of a plan.

Ray is optional (the ``ray`` extra). :func:`start_ray` connects to a cluster at ``address`` or
starts a local Ray with ``num_cpus`` CPUs; benchmark runs and option learning are the job, not
background work, so local workers run at normal priority rather than Ray's default niceness
(15), with which any other process on the machine would starve them.
"""

from __future__ import annotations

from types import ModuleType

from sharp_mj.core.exceptions import SharpError


class RayUnavailableError(SharpError):
    """Ray was asked for but is not installed."""


def start_ray(*, num_cpus: int, address: str | None = None) -> ModuleType:
    """The ``ray`` module, initialised (once per process)."""
    try:
        import ray
    except ImportError:
        raise RayUnavailableError(
            "the Ray backend needs Ray: pip install 'sharp-mj[ray]'"
        ) from None
    if not ray.is_initialized():
        if address is None:
            ray.init(
                num_cpus=num_cpus,
                include_dashboard=False,
                log_to_driver=False,
                _system_config={"worker_niceness": 0},
            )
        else:
            ray.init(address=address, log_to_driver=False)
    return ray
