"""Recorded pedestrian trajectories (ETH/UCY format): loading and resampling.

The ETH/UCY text format has one annotation per line, whitespace separated:
``frame_id  pedestrian_id  x  y`` (x, y in metres in the scene's world frame).
A pedestrian is annotated every ``frame_step`` frame ids while visible
(0.4 s per annotation step in the ETH and UCY sets). Three scenes ship with
sqpnav in ``sqpnav/data/ethucy`` (``eth``, ``hotel``, ``zara1``; sources and
citations in that folder's ``SOURCES.md`` and in ``docs/recorded_people.md``).

Rules (tested in ``tests/test_recorded.py``):

- time of an annotation = ``(frame − first frame of the file) · frame_dt``,
  ``frame_dt = annotation_dt / frame_step`` [s]; ``frame_step`` is inferred
  as the most common difference between consecutive frame ids of one
  pedestrian unless given (``eth.txt`` has 6 ids per 0.4 s, the others 10);
- a pedestrian's annotations are sorted by frame; repeated (frame, id) lines
  are an error naming the line;
- resampling to a step ``dt`` interpolates linearly between consecutive
  annotations of one pedestrian that are at most ``max_gap`` [s] apart; a
  longer gap means the person left the scene: absent (NaN) in between;
- no extrapolation: before the first and after the last annotation the
  person is absent (NaN).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sqpnav._validation import FloatArray, positive
from sqpnav.errors import ConfigError, InputError

__all__ = [
    "ANNOTATION_DT",
    "BUILTIN_SCENES",
    "RecordedScene",
    "builtin_scene_path",
    "load_recorded",
    "load_scene",
]

#: Seconds per annotation step of the ETH and UCY data sets.
ANNOTATION_DT = 0.4
#: Scenes shipped in ``sqpnav/data/ethucy``.
BUILTIN_SCENES = ("eth", "hotel", "zara1")


@dataclass(frozen=True, eq=False)
class RecordedScene:
    """Pedestrian positions on a uniform time grid (NaN where a person is absent).

    Attributes
    ----------
    name : str
        Scene name (built-in name or the file's stem).
    dt : float
        Grid step [s].
    positions : ndarray, shape (P, T, 2)
        Position of pedestrian ``p`` at time ``t·dt`` [m]; NaN when absent.
    velocities : ndarray, shape (P, T, 2)
        Velocity over the step from ``t`` to ``t + 1`` (forward difference;
        backward difference at a person's last sample; 0 for a single
        sample) [m/s]; NaN when absent.
    ids : ndarray of int, shape (P,)
        The file's pedestrian ids.
    """

    name: str
    dt: float
    positions: FloatArray
    velocities: FloatArray
    ids: NDArray[np.int64]

    def __post_init__(self) -> None:
        for arr in (self.positions, self.velocities, self.ids):
            arr.setflags(write=False)

    @property
    def num_people(self) -> int:
        """Number of pedestrians ``P``."""
        return int(self.positions.shape[0])

    @property
    def num_steps(self) -> int:
        """Number of time samples ``T``."""
        return int(self.positions.shape[1])

    @property
    def present(self) -> NDArray[np.bool_]:
        """(P, T) mask of the samples where a person is in the scene."""
        return np.asarray(np.isfinite(self.positions[..., 0]))

    def bounds(self) -> FloatArray:
        """``[[x_min, y_min], [x_max, y_max]]`` of every annotated position [m]."""
        p = self.positions[self.present]
        return np.array([p.min(axis=0), p.max(axis=0)])


def _parse(path: Path) -> NDArray[np.float64]:
    rows: list[tuple[float, float, float, float]] = []
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            parts = line.split()
            if not parts or parts[0].startswith("#"):
                continue
            if len(parts) != 4:
                raise InputError(
                    f"{path}:{lineno}: expected 4 columns 'frame pedestrian x y', "
                    f"got {len(parts)}: {line.strip()!r}"
                )
            try:
                vals = tuple(float(v) for v in parts)
            except ValueError:
                msg = f"{path}:{lineno}: non-numeric value in {line.strip()!r}"
                raise InputError(msg) from None
            if not all(math.isfinite(v) for v in vals):
                raise InputError(f"{path}:{lineno}: non-finite value in {line.strip()!r}")
            rows.append(vals)  # type: ignore[arg-type]
    if not rows:
        raise InputError(f"{path}: no annotations")
    return np.array(rows, dtype=np.float64)


def _infer_frame_step(frames: FloatArray, ids: FloatArray) -> float:
    diffs: list[FloatArray] = []
    for pid in np.unique(ids):
        f = np.sort(frames[ids == pid])
        if f.size > 1:
            diffs.append(np.diff(f))
    d = np.concatenate(diffs) if diffs else np.zeros(0)
    d = d[d > 0]
    if d.size == 0:
        raise InputError("cannot infer frame_step: no pedestrian has two annotations; pass it")
    vals, counts = np.unique(d, return_counts=True)
    return float(vals[np.argmax(counts)])


def load_recorded(
    path: str | Path,
    dt: float = 0.25,
    frame_step: float | None = None,
    annotation_dt: float = ANNOTATION_DT,
    max_gap: float | None = None,
    name: str | None = None,
) -> RecordedScene:
    """Load an ETH/UCY-format file and resample it to step ``dt``.

    Parameters
    ----------
    path : str or Path
        Text file with lines ``frame pedestrian x y`` [-, -, m, m].
    dt : float
        Output step [s] (the planner's / simulator's step).
    frame_step : float, optional
        Frame ids per annotation step (default: inferred, see the module docstring).
    annotation_dt : float
        Seconds per annotation step [s] (0.4 for ETH/UCY).
    max_gap : float, optional
        Longest time between two annotations of one person that is
        interpolated over [s] (default: 2.5 annotation steps, so one missing
        annotation is bridged and two are not).
    name : str, optional
        Scene name (default: the file's stem).

    Returns
    -------
    RecordedScene
        Time 0 is the file's first frame; the grid runs to its last.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"path: no such file {str(path)!r}")
    step = positive("dt", dt)
    ann = positive("annotation_dt", annotation_dt)
    data = _parse(p)
    frames, ids = data[:, 0], data[:, 1]
    if frame_step is None:
        fs = _infer_frame_step(frames, ids)
    else:
        fs = positive("frame_step", frame_step)
    gap = 2.5 * ann if max_gap is None else positive("max_gap", max_gap)
    frame_dt = ann / fs
    times = (frames - frames.min()) * frame_dt
    t_end = float(times.max())
    n_t = math.floor(t_end / step + 1e-9) + 1
    uids = np.unique(ids)
    pos = np.full((uids.size, n_t, 2), np.nan)
    for i, pid in enumerate(uids):
        sel = np.flatnonzero(ids == pid)
        t = times[sel]
        order = np.argsort(t, kind="stable")
        t, xy = t[order], data[sel[order], 2:]
        dup = np.flatnonzero(np.diff(t) == 0)
        if dup.size:
            fr = frames[sel[order]][dup[0]]
            raise InputError(f"{p}: pedestrian {pid:g} is annotated twice in frame {fr:g}")
        for a, b in _segments(t, gap):
            ta, tb = t[a:b], xy[a:b]
            lo = math.ceil(ta[0] / step - 1e-9)
            hi = math.floor(ta[-1] / step + 1e-9)
            if hi < lo:
                continue
            k = np.arange(lo, hi + 1)
            tk = np.clip(k * step, ta[0], ta[-1])
            pos[i, k, 0] = np.interp(tk, ta, tb[:, 0])
            pos[i, k, 1] = np.interp(tk, ta, tb[:, 1])
    return RecordedScene(
        name=name if name is not None else p.stem,
        dt=step,
        positions=pos,
        velocities=_velocities(pos, step),
        ids=uids.astype(np.int64),
    )


def _segments(t: FloatArray, gap: float) -> list[tuple[int, int]]:
    """Index ranges ``[a, b)`` of runs of annotations at most ``gap`` [s] apart."""
    cuts = np.flatnonzero(np.diff(t) > gap + 1e-9) + 1
    edges = [0, *cuts.tolist(), t.size]
    return [(edges[i], edges[i + 1]) for i in range(len(edges) - 1)]


def _velocities(pos: FloatArray, dt: float) -> FloatArray:
    fwd = np.full_like(pos, np.nan)
    fwd[:, :-1] = (pos[:, 1:] - pos[:, :-1]) / dt
    bwd = np.full_like(pos, np.nan)
    bwd[:, 1:] = fwd[:, :-1]
    vel = np.where(np.isfinite(fwd), fwd, bwd)
    present = np.isfinite(pos)
    return np.where(present & ~np.isfinite(vel), 0.0, vel)


def builtin_scene_path(name: str) -> Path:
    """Path of a shipped scene file (``eth``, ``hotel``, ``zara1``)."""
    if name not in BUILTIN_SCENES:
        raise ConfigError(f"scene must be one of {', '.join(BUILTIN_SCENES)}, got {name!r}")
    return Path(str(resources.files("sqpnav.data").joinpath("ethucy", f"{name}.txt")))


@functools.lru_cache(maxsize=16)
def load_scene(scene: str, dt: float = 0.25) -> RecordedScene:
    """A built-in scene by name, or any ETH/UCY-format file by path, resampled to ``dt``.

    Cached per ``(scene, dt)`` (the result is shared: do not modify its arrays).
    """
    if scene in BUILTIN_SCENES:
        return load_recorded(builtin_scene_path(scene), dt=dt, name=scene)
    return load_recorded(scene, dt=dt)
