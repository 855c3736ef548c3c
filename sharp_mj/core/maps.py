"""Occupancy maps in the ROS ``map_server`` format.

A map is a YAML file naming an image (PGM or PNG) plus its resolution and origin, exactly as
``map_server``/``nav2_map_server`` write them, so maps recorded on real robots load directly.

In memory, :class:`OccupancyMap` stores a boolean grid ``occupied[row, col]`` whose **row 0 is at
the bottom** (``y = origin_y``) and whose column 0 is at ``x = origin_x``; cell ``(r, c)`` covers
``[ox + c*res, ox + (c+1)*res) x [oy + r*res, oy + (r+1)*res)``. Images store row 0 at the top,
so loading and saving flip the rows. Unknown cells (between the two thresholds) are treated as
occupied, the conservative choice for planning.
"""

from __future__ import annotations

import hashlib
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from PIL import Image, UnidentifiedImageError

from sharp_mj.core.exceptions import ArgumentError, MapError

_REQUIRED_KEYS = ("image", "resolution", "origin")
_MODES = ("trinary", "scale", "raw")
# The largest map image read [cells]: 250 x 250 m at 0.05 m, ten times the 75 m maps' side. A
# header that claims more is refused before any pixel is decoded.
MAX_MAP_CELLS = 25_000_000


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A 2D occupancy grid.

    Attributes:
        occupied: Boolean grid, ``True`` where the cell is an obstacle; row 0 at the bottom.
        resolution: Cell size in [m].
        origin: World ``(x, y)`` in [m] of the lower-left corner of cell ``(0, 0)``.
        name: A label for messages and recordings.
    """

    occupied: NDArray[np.bool_]
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    name: str = ""

    def __post_init__(self) -> None:
        grid = np.asarray(self.occupied)
        if grid.ndim != 2 or grid.shape[0] < 2 or grid.shape[1] < 2:
            raise MapError(
                f"map {self.name!r}: the grid must be 2D and at least 2x2, got {grid.shape}"
            )
        if not (isinstance(self.resolution, int | float) and math.isfinite(self.resolution)):
            raise MapError(f"map {self.name!r}: resolution must be a finite number")
        if self.resolution <= 0:
            raise MapError(f"map {self.name!r}: resolution must be positive, got {self.resolution}")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 2 or not all(math.isfinite(v) for v in origin):
            raise MapError(
                f"map {self.name!r}: origin must be two finite numbers, got {self.origin}"
            )
        grid = np.ascontiguousarray(grid, dtype=bool)
        grid.setflags(write=False)
        object.__setattr__(self, "occupied", grid)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "resolution", float(self.resolution))

    # -- geometry ---------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of the grid."""
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def free(self) -> NDArray[np.bool_]:
        """Boolean grid, ``True`` where the cell is free."""
        return ~self.occupied

    @property
    def size(self) -> tuple[float, float]:
        """``(width, height)`` of the map in [m]."""
        rows, cols = self.shape
        return cols * self.resolution, rows * self.resolution

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` in [m]."""
        w, h = self.size
        return self.origin[0], self.origin[0] + w, self.origin[1], self.origin[1] + h

    def cell_of(self, xy: ArrayLike) -> NDArray[np.int64]:
        """``(..., 2)`` array of ``(row, col)`` of the cells holding points ``(..., 2)``.

        Points outside the map get indices outside the grid; see :meth:`contains`.
        """
        xy = np.asarray(xy, dtype=float)
        col = np.floor((xy[..., 0] - self.origin[0]) / self.resolution)
        row = np.floor((xy[..., 1] - self.origin[1]) / self.resolution)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def center_of(self, cells: ArrayLike) -> NDArray[np.float64]:
        """World ``(x, y)`` of the centres of cells ``(..., 2)`` given as ``(row, col)``."""
        cells = np.asarray(cells, dtype=float)
        x = self.origin[0] + (cells[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (cells[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def contains(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """Whether points lie inside the map's bounds."""
        xy = np.asarray(xy, dtype=float)
        xmin, xmax, ymin, ymax = self.bounds
        return (
            (xy[..., 0] >= xmin) & (xy[..., 0] < xmax) & (xy[..., 1] >= ymin) & (xy[..., 1] < ymax)
        )

    def is_occupied_at(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """Whether points fall in occupied cells; points outside the map count as occupied."""
        xy = np.asarray(xy, dtype=float)
        inside = self.contains(xy)
        cells = self.cell_of(xy)
        rows = np.clip(cells[..., 0], 0, self.shape[0] - 1)
        cols = np.clip(cells[..., 1], 0, self.shape[1] - 1)
        return ~inside | self.occupied[rows, cols]

    def sha256(self) -> str:
        """Digest of the grid, resolution and origin (not the name)."""
        h = hashlib.sha256()
        h.update(np.asarray(self.shape, dtype=np.int64).tobytes())
        h.update(np.packbits(self.occupied).tobytes())
        h.update(np.asarray([self.resolution, *self.origin], dtype=np.float64).tobytes())
        return h.hexdigest()

    def with_name(self, name: str) -> OccupancyMap:
        return OccupancyMap(self.occupied, self.resolution, self.origin, name)

    def validate(self) -> OccupancyMap:
        """Raise :class:`MapError` if the map has no free cell; return the map otherwise."""
        if not self.free.any():
            raise MapError(
                f"map {self.name!r} has no free space (every cell is occupied or unknown)"
            )
        return self


# -- ROS map_server I/O ---------------------------------------------------------------------
def _fail(path: Path, problem: str) -> MapError:
    return MapError(f"{path}: {problem}")


def _read_yaml(path: Path) -> dict[str, Any]:
    if path.is_dir():
        raise _fail(path, "is a folder, not a map YAML file")
    if not path.is_file():
        raise _fail(path, "map YAML file not found")
    try:
        meta = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise _fail(path, f"not valid YAML ({exc.__class__.__name__}: {exc})") from None
    except UnicodeDecodeError:
        raise _fail(path, "not a text file") from None
    if not isinstance(meta, dict):
        raise _fail(path, "expected a YAML mapping with keys image, resolution, origin")
    missing = [k for k in _REQUIRED_KEYS if k not in meta]
    if missing:
        raise _fail(path, f"missing key(s): {', '.join(missing)}")
    return meta


def _number(path: Path, meta: dict[str, Any], key: str, default: float | None = None) -> float:
    value = meta.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(path, f"{key} must be a finite number, got {value!r}")
    return float(value)


def load_map(path: str | Path) -> OccupancyMap:
    """Load a map from a ``map_server`` YAML file (and the image it names).

    Raises:
        MapError: naming the file and the problem, if anything is missing or malformed.
    """
    if not isinstance(path, str | Path):
        raise MapError(f"a map is the path of a YAML file, got {path!r}")
    path = Path(path)
    meta = _read_yaml(path)
    resolution = _number(path, meta, "resolution")
    if resolution <= 0:
        raise _fail(path, f"resolution must be positive, got {resolution}")
    origin = meta["origin"]
    if not isinstance(origin, list | tuple) or len(origin) not in (2, 3):
        raise _fail(path, f"origin must be [x, y, yaw], got {origin!r}")
    if not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in origin
    ):
        raise _fail(path, f"origin must hold finite numbers, got {origin!r}")
    if len(origin) == 3 and abs(float(origin[2])) > 1e-9:
        raise _fail(path, f"rotated maps (origin yaw {origin[2]}) are not supported")
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise _fail(path, f"negate must be 0 or 1, got {negate!r}")
    occ_t = _number(path, meta, "occupied_thresh", 0.65)
    free_t = _number(path, meta, "free_thresh", 0.196)
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise _fail(path, f"need 0 <= free_thresh <= occupied_thresh <= 1, got {free_t}, {occ_t}")
    mode = meta.get("mode", "trinary")
    if mode not in _MODES:
        raise _fail(path, f"mode must be one of {', '.join(_MODES)}, got {mode!r}")
    if not isinstance(meta["image"], str) or not meta["image"]:
        raise _fail(path, f"image must be a file name, got {meta['image']!r}")
    image_path = (path.parent / meta["image"]).resolve()
    if not image_path.is_file():
        raise _fail(path, f"image file {meta['image']!r} not found (looked in {image_path})")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(image_path) as img:  # reads the header only
                width, height = img.size
                if width * height > MAX_MAP_CELLS:
                    raise _fail(
                        image_path,
                        f"the map image is {width} x {height} pixels, more than the "
                        f"{MAX_MAP_CELLS:,} cells a map may hold",
                    )
                pixels = np.asarray(img.convert("L"), dtype=np.float64)
    except Image.DecompressionBombError as exc:  # Pillow's own limit, checked on opening
        size = re.search(r"\((\d+) pixels\)", str(exc))
        cells = f"{int(size[1]):,} pixels" if size else "more pixels than Pillow reads"
        raise _fail(
            image_path,
            f"the map image is {cells}, more than the {MAX_MAP_CELLS:,} cells a map may hold",
        ) from None
    except (UnidentifiedImageError, OSError) as exc:
        raise _fail(image_path, f"cannot read the map image ({exc})") from None
    if mode == "raw":
        occ = pixels / 100.0  # raw: values are occupancy percentages
    else:
        occ = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    occupied = occ > occ_t
    if mode == "trinary" or mode == "raw" or mode == "scale":
        unknown = (occ >= free_t) & ~occupied
        occupied = occupied | unknown
    grid = occupied[::-1]  # image row 0 is the top of the map
    name = str(meta.get("name", path.stem))
    try:
        result = OccupancyMap(grid, resolution, (float(origin[0]), float(origin[1])), name)
    except MapError as exc:
        raise _fail(path, str(exc)) from None
    try:
        return result.validate()
    except MapError:
        raise _fail(path, "the map has no free space (every cell is occupied or unknown)") from None


def save_map(occ_map: OccupancyMap, yaml_path: str | Path, *, image_format: str = "png") -> Path:
    """Write ``occ_map`` as ``map_server`` YAML plus image (``png`` or ``pgm``) beside it.

    Occupied cells are written as 0 and free cells as 254, like ``map_saver``. Both files are
    written to temporary names first and renamed, so an interrupted save leaves no partial map.
    """
    yaml_path = Path(yaml_path)
    if image_format not in ("png", "pgm"):
        raise ArgumentError(f"image_format must be 'png' or 'pgm', got {image_format!r}")
    image_path = yaml_path.with_suffix(f".{image_format}")
    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    pixels = np.where(occ_map.occupied[::-1], 0, 254).astype(np.uint8)
    meta = {
        "image": image_path.name,
        "resolution": occ_map.resolution,
        "origin": [occ_map.origin[0], occ_map.origin[1], 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
    }
    tmp_img = image_path.with_name(f".{image_path.name}.tmp")
    tmp_yaml = yaml_path.with_name(f".{yaml_path.name}.tmp")
    Image.fromarray(pixels, mode="L").save(
        tmp_img, format=image_format.upper().replace("PGM", "PPM")
    )
    tmp_yaml.write_text(yaml.safe_dump(meta, sort_keys=False))
    tmp_img.replace(image_path)
    tmp_yaml.replace(yaml_path)
    return yaml_path
