"""Read and write maps in the ROS ``map_server`` format (a YAML file + a PGM/PNG image).

The YAML keys (ROS ``map_server`` / Nav2 ``nav2_map_server``):

``image``
    Image path, absolute or relative to the YAML file (PGM read natively; PNG
    and other formats through Pillow, when installed).
``resolution``
    [m/cell].
``origin``
    ``[x, y, yaw]``: the pose of the lower-left pixel's outer corner [m, m, rad].
``negate``
    0 or 1; with 0 a pixel of value ``x`` (0..255, channels averaged) has
    occupancy ``p = (255 − x) / 255`` (black is occupied), with 1 ``p = x / 255``.
``occupied_thresh``, ``free_thresh``
    ``mode: trinary`` (the default) gives 100 where ``p > occupied_thresh``,
    0 where ``p < free_thresh`` and −1 (unknown) in between; ``mode: scale``
    gives the same 100 and 0 and ``round(99·(p − free)/(occupied − free))`` in
    between (−1 where the pixel is transparent); ``mode: raw`` stores ``x``
    itself (values above 100 become unknown).

The image's first row is the top of the map (y decreases down the image), so
rows are flipped into :class:`~sqpnav.maps.grid.OccupancyGrid`'s bottom-up
order on loading and back on saving.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from sqpnav.errors import InputError
from sqpnav.maps.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

__all__ = [
    "MAP_MODES",
    "load_map_server",
    "occupancy_from_pixels",
    "read_pgm",
    "save_map_server",
    "write_pgm",
]

#: the ``mode`` values of a map_server YAML file
MAP_MODES = ("trinary", "scale", "raw")

_REQUIRED = ("image", "resolution", "origin", "occupied_thresh", "free_thresh")


# ---------------------------------------------------------------------- PGM images
def read_pgm(path: str | os.PathLike[str]) -> NDArray[np.uint16]:
    """Pixels (H, W) of a binary (P5) or ASCII (P2) PGM file, first row = top of the image.

    ``maxval`` up to 65535 (16-bit P5 is big-endian, as the format says);
    values are rescaled to 0..255 when ``maxval`` is not 255.
    """
    raw = Path(path).read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:  # magic, width, height, maxval (comments start with '#')
        while pos < len(raw) and raw[pos : pos + 1].isspace():
            pos += 1
        if pos >= len(raw):
            raise InputError(f"{path}: truncated PGM header")
        if raw[pos : pos + 1] == b"#":
            end = raw.find(b"\n", pos)
            pos = len(raw) if end < 0 else end + 1
            continue
        start = pos
        while pos < len(raw) and not raw[pos : pos + 1].isspace():
            pos += 1
        tokens.append(raw[start:pos])
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise InputError(f"{path}: not a PGM image (magic {magic!r}, expected P5 or P2)")
    try:
        w, h, maxval = (int(t) for t in tokens[1:])
    except ValueError as exc:
        raise InputError(f"{path}: bad PGM header {tokens!r}") from exc
    if w < 1 or h < 1 or not 1 <= maxval <= 65535:
        raise InputError(f"{path}: bad PGM size {w}x{h} or maxval {maxval}")
    if magic == b"P5":
        body = raw[pos + 1 :]  # exactly one whitespace byte after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = w * h * dtype.itemsize
        if len(body) < need:
            raise InputError(f"{path}: PGM data has {len(body)} bytes, expected {need}")
        pixels = np.frombuffer(body[:need], dtype=dtype).reshape(h, w).astype(np.float64)
    else:
        vals = raw[pos:].split()
        if len(vals) < w * h:
            raise InputError(f"{path}: PGM data has {len(vals)} values, expected {w * h}")
        pixels = np.array([int(v) for v in vals[: w * h]], dtype=np.float64).reshape(h, w)
    if maxval != 255:
        pixels = np.round(pixels * (255.0 / maxval))
    return np.clip(pixels, 0, 255).astype(np.uint16)


def write_pgm(path: str | os.PathLike[str], pixels: NDArray[Any]) -> None:
    """Write 8-bit pixels (H, W) as a binary PGM (P5), first row = top of the image."""
    px = np.asarray(pixels)
    if px.ndim != 2:
        raise InputError(f"pixels must be a 2-D array, got shape {px.shape}")
    h, w = px.shape
    header = f"P5\n# sqpnav\n{w} {h}\n255\n".encode()
    Path(path).write_bytes(header + np.clip(px, 0, 255).astype(np.uint8).tobytes())


def _read_image(path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Grey values (H, W) in 0..255 (channels averaged) and alpha (H, W) in [0, 1] or None."""
    if path.suffix.lower() in (".pgm", ".pnm"):
        return read_pgm(path).astype(np.float64), None
    try:
        from PIL import Image
    except ImportError as exc:  # pragma: no cover - Pillow comes with matplotlib
        raise InputError(f"{path}: reading {path.suffix} images needs Pillow") from exc
    with Image.open(path) as img:
        arr = np.asarray(img, dtype=np.float64)
    if arr.ndim == 2:
        return arr, None
    if arr.shape[2] in (2, 4):  # LA or RGBA
        return arr[..., :-1].mean(axis=2), arr[..., -1] / 255.0
    return arr.mean(axis=2), None


# ---------------------------------------------------------------------- YAML
def _number(meta: dict[str, Any], key: str, path: Path) -> float:
    value = meta[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{path}: {key} must be a finite number, got {value!r}")
    return float(value)


def load_map_server(path: str | os.PathLike[str], frame_id: str = "map") -> OccupancyGrid:
    """Load a ROS map_server map (YAML + image) as an :class:`OccupancyGrid`.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file.
    frame_id : str
        World frame name of the grid.

    Raises
    ------
    InputError
        A missing or bad key (named), an unreadable image.
    """
    ypath = Path(path)
    try:
        meta = yaml.safe_load(ypath.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"{ypath}: cannot read the map YAML: {exc}") from exc
    if not isinstance(meta, dict):
        raise InputError(f"{ypath}: a map YAML must be a mapping, got {type(meta).__name__}")
    missing = [k for k in _REQUIRED if k not in meta]
    if missing:
        raise InputError(f"{ypath}: missing key(s) {', '.join(missing)}")
    res = _number(meta, "resolution", ypath)
    if res <= 0:
        raise InputError(f"{ypath}: resolution must be > 0, got {meta['resolution']!r}")
    origin = meta["origin"]
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise InputError(f"{ypath}: origin must be [x, y, yaw], got {origin!r}")
    occ_t = _number(meta, "occupied_thresh", ypath)
    free_t = _number(meta, "free_thresh", ypath)
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise InputError(
            f"{ypath}: need 0 <= free_thresh <= occupied_thresh <= 1, got {free_t} and {occ_t}"
        )
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise InputError(f"{ypath}: negate must be 0 or 1, got {negate!r}")
    mode = str(meta.get("mode", "trinary")).lower()
    if mode not in MAP_MODES:
        raise InputError(f"{ypath}: mode must be one of {', '.join(MAP_MODES)}, got {mode!r}")
    image = Path(str(meta["image"]))
    if not image.is_absolute():
        image = ypath.parent / image
    if not image.is_file():
        raise InputError(f"{ypath}: image {str(image)!r} is not a file")
    grey, alpha = _read_image(image)
    data = occupancy_from_pixels(grey, alpha, bool(negate), occ_t, free_t, mode)
    origin_arr = np.array([float(o) for o in origin])
    return OccupancyGrid(
        data=data[::-1].copy(), resolution=res, origin=origin_arr, frame_id=frame_id
    )


def occupancy_from_pixels(
    grey: NDArray[np.float64],
    alpha: NDArray[np.float64] | None,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str,
) -> NDArray[np.int8]:
    """Cell values (H, W) from pixel grey values in 0..255 (image order) by map_server's rules."""
    if mode == "raw":
        x = np.round(grey).astype(np.int64)
        return np.where(x > 100, UNKNOWN, x).astype(np.int8)
    p = grey / 255.0 if negate else (255.0 - grey) / 255.0
    out = np.full(grey.shape, UNKNOWN, dtype=np.int64)
    if mode == "scale":
        span = max(occupied_thresh - free_thresh, 1e-12)
        out = np.round(99.0 * (p - free_thresh) / span).astype(np.int64)
        out = np.clip(out, 0, 99)
    out[p > occupied_thresh] = OCCUPIED
    out[p < free_thresh] = FREE
    if mode == "scale" and alpha is not None:
        out[alpha < 1.0] = UNKNOWN
    return out.astype(np.int8)


def save_map_server(
    grid: OccupancyGrid,
    path: str | os.PathLike[str],
    image: str | None = None,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
) -> Path:
    """Write ``grid`` as a map_server map (trinary PGM + YAML); returns the YAML path.

    Free cells are written white (254), occupied black (0), unknown grey (205),
    as ROS's ``map_saver`` does; cells with 1..99 % are thresholded at the
    given thresholds first. ``image`` defaults to the YAML name with ``.pgm``.
    Loading the result with :func:`load_map_server` returns a grid equal to
    ``grid`` (after that thresholding).
    """
    ypath = Path(path)
    img_name = image or ypath.with_suffix(".pgm").name
    d = grid.data.astype(np.int64)
    px = np.full(d.shape, 205, dtype=np.uint8)
    px[(d >= 0) & (d < free_thresh * 100)] = 254
    px[d > occupied_thresh * 100] = 0
    write_pgm(ypath.parent / img_name, px[::-1])
    meta = {
        "image": img_name,
        "mode": "trinary",
        "resolution": float(grid.resolution),
        "origin": [float(v) for v in grid.origin],
        "negate": 0,
        "occupied_thresh": float(occupied_thresh),
        "free_thresh": float(free_thresh),
    }
    ypath.write_text(yaml.safe_dump(meta, sort_keys=False))
    return ypath
