"""Extension through the ``sharp_mj.plugins`` entry-point group.

An installed package adds robots and environments by declaring, in its ``pyproject.toml``::

    [project.entry-points."sharp_mj.plugins"]
    my_robots = "my_package.sharp_plugin:register"

where ``register()`` takes no argument and calls :func:`sharp_mj.tasks.register_robot` /
:func:`sharp_mj.tasks.register_environment`. Plugins are loaded once, the first time the suite is
used, in entry-point name order; a failing plugin raises :class:`PluginError` naming it.
"""

from __future__ import annotations

from importlib import metadata

from sharp_mj.core.exceptions import SharpError

GROUP = "sharp_mj.plugins"
_loaded = False


class PluginError(SharpError):
    """A ``sharp_mj.plugins`` entry point failed to load or to register."""


def load_plugins(*, force: bool = False) -> tuple[str, ...]:
    """Run every ``sharp_mj.plugins`` entry point once; returns their names."""
    global _loaded
    if _loaded and not force:
        return ()
    _loaded = True
    names = []
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: e.name):
        try:
            register = ep.load()
            register()
        except SharpError as exc:
            raise PluginError(f"plugin {ep.name!r} ({ep.value}) failed: {exc}") from exc
        except Exception as exc:
            raise PluginError(
                f"plugin {ep.name!r} ({ep.value}) failed: {type(exc).__name__}: {exc}"
            ) from exc
        names.append(ep.name)
    return tuple(names)
