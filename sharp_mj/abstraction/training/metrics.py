"""Quality of a learned abstraction against a map's known doors and rooms.

Definitions (also stated in ``docs/model_card_critical_regions.md``):

* **Door recall**: the fraction of doors whose opening (the rectangle cut through the wall) holds
  or touches (8-neighbourhood) a cell of a critical region of the abstraction.
* **Pixel IoU**: on the predictor's 0.2 m grid, free cells with predicted probability >= the
  threshold versus free cells of the label, intersection over union (pooled over maps).
* **A room contains an abstract state** when the state's critical region has at least one cell
  inside the room's rectangle (its interior between the wall faces). **Abstract states per room**
  counts, for every room, the states whose regions have a cell inside it. The stricter **rooms
  with a centroid** counts rooms whose rectangle holds a state's region centroid.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from sharp_mj.environments.floorplan import Rect, cells_in


@dataclass(frozen=True)
class MapMetrics:
    """The figures of one map.

    Attributes:
        map_id: Which map.
        n_doors: Known doors.
        doors_hit: Doors that hold or touch a critical region.
        n_rooms: Rooms (corridors included).
        rooms_with_state: Rooms holding a cell of some state's critical region.
        rooms_with_centroid: Rooms holding some state's region centroid.
        states_in_rooms: Sum over rooms of the states whose regions have a cell in the room.
        n_states: Abstract states (synthetic ones included).
        n_synthetic: States added for free components with no predicted region.
        intersection: Pixel-IoU numerator [cells of 0.2 m], ``-1`` without a label.
        union: Pixel-IoU denominator [cells of 0.2 m], ``-1`` without a label.
    """

    map_id: str
    n_doors: int
    doors_hit: int
    n_rooms: int
    rooms_with_state: int
    rooms_with_centroid: int
    states_in_rooms: int
    n_states: int
    n_synthetic: int
    intersection: int = -1
    union: int = -1

    @property
    def door_recall(self) -> float:
        return self.doors_hit / self.n_doors if self.n_doors else 1.0

    @property
    def room_fraction(self) -> float:
        return self.rooms_with_state / self.n_rooms if self.n_rooms else 1.0

    @property
    def iou(self) -> float:
        return self.intersection / self.union if self.union > 0 else float("nan")


def _rect_cells(
    rect: NDArray[np.floating], shape: tuple[int, int], resolution: float
) -> tuple[slice, slice]:
    return cells_in(Rect(*(float(v) for v in rect)), shape, resolution)


def door_hits(
    region_labels: NDArray[np.integer], doors: NDArray[np.floating], resolution: float
) -> NDArray[np.bool_]:
    """Per door ``[xmin, ymin, xmax, ymax]`` (origin (0, 0)): does a region hold or touch it."""
    touched = ndimage.binary_dilation(region_labels >= 0, np.ones((3, 3), dtype=bool))
    return np.array(
        [touched[_rect_cells(d, region_labels.shape, resolution)].any() for d in doors], dtype=bool
    )


def states_per_room(
    region_labels: NDArray[np.integer], rooms: NDArray[np.floating], resolution: float
) -> NDArray[np.int64]:
    """Per room rectangle, the number of distinct regions with a cell inside it."""
    out = []
    for rect in rooms:
        inside = region_labels[_rect_cells(rect, region_labels.shape, resolution)]
        out.append(np.unique(inside[inside >= 0]).size)
    return np.asarray(out, dtype=np.int64)


def rooms_with_centroid(
    centroids: NDArray[np.floating], rooms: NDArray[np.floating]
) -> NDArray[np.bool_]:
    """Per room rectangle, whether some centroid ``(x, y)`` lies in it."""
    c = np.asarray(centroids, dtype=float).reshape(-1, 2)
    r = np.asarray(rooms, dtype=float).reshape(-1, 4)
    inside = (
        (c[None, :, 0] >= r[:, None, 0])
        & (c[None, :, 0] <= r[:, None, 2])
        & (c[None, :, 1] >= r[:, None, 1])
        & (c[None, :, 1] <= r[:, None, 3])
    )
    return np.asarray(inside.any(axis=1))


def iou_counts(
    predicted: NDArray[np.bool_], label: NDArray[np.bool_], free: NDArray[np.bool_]
) -> tuple[int, int]:
    """``(intersection, union)`` of two masks restricted to ``free``."""
    p, t = predicted & free, label & free
    return int((p & t).sum()), int((p | t).sum())


def map_metrics(
    map_id: str,
    *,
    region_labels: NDArray[np.integer],
    centroids: NDArray[np.floating],
    synthetic: NDArray[np.bool_],
    doors: NDArray[np.floating],
    rooms: NDArray[np.floating],
    resolution: float,
    iou: tuple[int, int] = (-1, -1),
) -> MapMetrics:
    """The figures of one map from an abstraction's regions (see the module docstring)."""
    per_room = states_per_room(region_labels, rooms, resolution)
    return MapMetrics(
        map_id=map_id,
        n_doors=len(doors),
        doors_hit=int(door_hits(region_labels, doors, resolution).sum()),
        n_rooms=len(rooms),
        rooms_with_state=int((per_room > 0).sum()),
        rooms_with_centroid=int(rooms_with_centroid(centroids, rooms).sum()),
        states_in_rooms=int(per_room.sum()),
        n_states=int(np.asarray(synthetic).size),
        n_synthetic=int(np.asarray(synthetic).sum()),
        intersection=iou[0],
        union=iou[1],
    )


def summarize(metrics: Sequence[MapMetrics]) -> dict[str, float]:
    """Pooled figures over maps: door recall, room fractions, IoU, states per room."""
    total = {k: sum(getattr(m, k) for m in metrics) for k in asdict(metrics[0]) if k != "map_id"}
    labelled = [m for m in metrics if m.union >= 0]
    inter = sum(m.intersection for m in labelled)
    union = sum(m.union for m in labelled)
    rooms = max(total["n_rooms"], 1)
    return {
        "maps": len(metrics),
        "doors": total["n_doors"],
        "door_recall": total["doors_hit"] / max(total["n_doors"], 1),
        "rooms": total["n_rooms"],
        "room_fraction": total["rooms_with_state"] / rooms,
        "room_centroid_fraction": total["rooms_with_centroid"] / rooms,
        "states_per_room": total["states_in_rooms"] / rooms,
        "states": total["n_states"],
        "states_over_rooms": total["n_states"] / rooms,
        "synthetic": total["n_synthetic"],
        "pixel_iou": inter / union if union > 0 else float("nan"),
    }
