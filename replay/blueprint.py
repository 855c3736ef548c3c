"""The default Rerun layout of a sharp-mj recording.

Left: the 3D world seen from above (map, RBVD colouring, every episode's robot, target and guide)
and the top-down 2D map (occupancy image, RBVD labels, episode paths). Right: reward,
distance-to-goal and active-option plots, and the text log (episode starts and ends, option
switches, plans).
"""

from __future__ import annotations

import rerun.blueprint as rrb

from sharp_mj.replay.paths import PATHS, EntityPaths


def make_blueprint(
    bounds: tuple[float, float, float, float] | None = None,
    *,
    paths: EntityPaths = PATHS,
) -> rrb.Blueprint:
    """The default blueprint; ``bounds`` ``(xmin, xmax, ymin, ymax)`` [m] aims the top-down eye."""
    eye = None
    if bounds is not None:
        xmin, xmax, ymin, ymax = bounds
        cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
        extent = max(xmax - xmin, ymax - ymin, 1.0)
        eye = rrb.EyeControls3D(
            position=[cx, cy - 0.05 * extent, 1.3 * extent],
            look_target=[cx, cy, 0.0],
            eye_up=[0.0, 0.0, 1.0],
        )
    world = rrb.Spatial3DView(origin=paths.world, name="world (top-down)", eye_controls=eye)
    map2d = rrb.Spatial2DView(origin=paths.map2d, name="map and RBVD")
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin=f"{paths.plots}/reward", name="reward"),
        rrb.TimeSeriesView(origin=f"{paths.plots}/distance_to_goal", name="distance to goal [m]"),
        rrb.TimeSeriesView(origin=f"{paths.plots}/option", name="active option"),
        rrb.TextLogView(origin=paths.log, name="events"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(world, map2d, row_shares=[3, 2]), plots, column_shares=[3, 2]),
        collapse_panels=False,
    )
