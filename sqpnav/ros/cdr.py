"""CDR encoding of the ROS 2 messages sqpnav records (little-endian XCDR1).

ROS 2's default middleware serializes messages as OMG CDR: a 4-byte
encapsulation header ``00 01 00 00`` (CDR, little endian), then the fields in
definition order, each primitive aligned to its own size (8 for ``float64``)
counted from the end of the header; strings are a ``uint32`` length that
includes the terminating NUL, the bytes and the NUL; sequences are a
``uint32`` count then the elements; fixed arrays have no count.

The encoders here are written per message type with ``struct`` and numpy
(a whole ``geometry_msgs/Point[]`` is one ``tobytes()``), because a generic
field-by-field encoder costs milliseconds per ``MarkerArray``: the recorder
must stay cheap next to a planning step. Tests decode every message with
``mcap_ros2``'s independent decoder, built from the shipped definitions.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sqpnav._validation import FloatArray

__all__ = [
    "CdrWriter",
    "MarkerSpec",
    "Transform",
    "encode_marker_array",
    "encode_occupancy_grid",
    "encode_odometry",
    "encode_path",
    "encode_pose_stamped",
    "encode_tf",
    "encode_twist",
    "split_stamp",
]

_HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_STAMP = struct.Struct("<iI")
_3I = struct.Struct("<iii")
_3D = struct.Struct("<3d")
_4D = struct.Struct("<4d")
_6D = struct.Struct("<6d")
_7D = struct.Struct("<7d")
_4F = struct.Struct("<4f")
_F2U = struct.Struct("<fII")
_ZERO36 = bytes(8 * 36)


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """Nanoseconds → ``builtin_interfaces/Time`` ``(sec, nanosec)`` with ``0 <= nanosec < 1e9``."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return sec, nsec


class CdrWriter:
    """Appends CDR-encoded fields to a buffer that starts with the encapsulation header."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(_HEADER)

    def align(self, size: int) -> None:
        """Pad with zeros so the next field starts at a multiple of ``size`` (after the header)."""
        pad = -(len(self.buf) - 4) % size
        if pad:
            self.buf += bytes(pad)

    def u32(self, value: int) -> None:
        """``uint32`` (sequence counts and lengths too)."""
        self.align(4)
        self.buf += _U32.pack(value)

    def i32(self, value: int) -> None:
        """``int32``."""
        self.align(4)
        self.buf += _I32.pack(value)

    def string(self, text: str) -> None:
        """``string``: length with the NUL, UTF-8 bytes, NUL."""
        data = text.encode()
        self.align(4)
        self.buf += _U32.pack(len(data) + 1)
        self.buf += data
        self.buf += b"\x00"

    def boolean(self, value: bool) -> None:
        """``bool`` (one byte)."""
        self.buf += b"\x01" if value else b"\x00"

    def header(self, stamp_ns: int, frame_id: str) -> None:
        """``std_msgs/Header``: ``builtin_interfaces/Time stamp``, ``string frame_id``."""
        self.align(4)
        self.buf += _STAMP.pack(*split_stamp(stamp_ns))
        self.string(frame_id)

    def float64s(self, packer: struct.Struct, values: Sequence[float]) -> None:
        """A run of ``float64`` fields (Point, Quaternion, Pose, ...)."""
        self.align(8)
        self.buf += packer.pack(*values)

    def float64_array(self, values: FloatArray) -> None:
        """Contiguous ``float64`` values (fixed arrays, or the elements of a ``Point[]``)."""
        self.align(8)
        self.buf += np.ascontiguousarray(values, dtype="<f8").tobytes()

    def bytes_seq(self, data: bytes) -> None:
        """``uint8[]`` / ``int8[]``: count, then the bytes."""
        self.u32(len(data))
        self.buf += data

    def getvalue(self) -> bytes:
        """The encoded message."""
        return bytes(self.buf)


def _pose(w: CdrWriter, position: Sequence[float], orientation: Sequence[float]) -> None:
    w.float64s(_7D, (*position, *orientation))


def encode_twist(linear: Sequence[float], angular: Sequence[float]) -> bytes:
    """``geometry_msgs/msg/Twist`` from ``linear`` (3,) [m/s] and ``angular`` (3,) [rad/s]."""
    w = CdrWriter()
    w.float64s(_6D, (*linear, *angular))
    return w.getvalue()


def encode_odometry(
    stamp_ns: int,
    frame_id: str,
    child_frame_id: str,
    position: Sequence[float],
    orientation: Sequence[float],
    linear: Sequence[float],
    angular: Sequence[float],
    pose_covariance: FloatArray | None = None,
    twist_covariance: FloatArray | None = None,
) -> bytes:
    """``nav_msgs/msg/Odometry``.

    Parameters
    ----------
    stamp_ns : int
        Header stamp [ns].
    frame_id, child_frame_id : str
        Pose frame (e.g. ``odom``) and twist frame (``base_link``).
    position : (3,) [m]; orientation : (4,) quaternion ``x, y, z, w``.
    linear : (3,) [m/s]; angular : (3,) [rad/s], in ``child_frame_id``.
    pose_covariance, twist_covariance : (36,) or (6, 6), optional
        Row-major covariances (default zeros).
    """
    w = CdrWriter()
    w.header(stamp_ns, frame_id)
    w.string(child_frame_id)
    _pose(w, position, orientation)
    if pose_covariance is None:
        w.align(8)
        w.buf += _ZERO36
    else:
        w.float64_array(np.asarray(pose_covariance).reshape(36))
    w.float64s(_6D, (*linear, *angular))
    if twist_covariance is None:
        w.buf += _ZERO36
    else:
        w.float64_array(np.asarray(twist_covariance).reshape(36))
    return w.getvalue()


def encode_pose_stamped(
    stamp_ns: int, frame_id: str, position: Sequence[float], orientation: Sequence[float]
) -> bytes:
    """``geometry_msgs/msg/PoseStamped``: position (3,) [m], orientation (4,) ``x, y, z, w``."""
    w = CdrWriter()
    w.header(stamp_ns, frame_id)
    _pose(w, position, orientation)
    return w.getvalue()


def encode_path(
    stamp_ns: int, frame_id: str, positions: FloatArray, orientations: FloatArray
) -> bytes:
    """``nav_msgs/msg/Path``: every pose stamped ``stamp_ns`` in ``frame_id``.

    Parameters
    ----------
    positions : ndarray, shape (K, 3)
        [m].
    orientations : ndarray, shape (K, 4)
        Quaternions ``x, y, z, w``.
    """
    poses = np.hstack([np.asarray(positions, np.float64), np.asarray(orientations, np.float64)])
    w = CdrWriter()
    w.header(stamp_ns, frame_id)
    k = int(poses.shape[0])
    w.u32(k)
    if k == 0:
        return w.getvalue()
    frame = frame_id.encode()
    head = _STAMP.pack(*split_stamp(stamp_ns)) + _U32.pack(len(frame) + 1) + frame + b"\x00"
    # the first pose starts 4-aligned; after its 7 doubles every later pose starts 8-aligned,
    # so all later poses share one padded header
    w.buf += head
    w.float64_array(poses[0])
    if k > 1:
        prefix = head + bytes(-len(head) % 8)
        rows = np.empty((k - 1, len(prefix) + 56), dtype=np.uint8)
        rows[:, : len(prefix)] = np.frombuffer(prefix, dtype=np.uint8)
        rows[:, len(prefix) :] = np.ascontiguousarray(poses[1:], dtype="<f8").view(np.uint8)
        w.buf += rows.tobytes()
    return w.getvalue()


@dataclass(frozen=True)
class Transform:
    """One ``geometry_msgs/TransformStamped``: ``child`` in ``parent`` at ``stamp_ns``.

    ``translation`` (3,) [m], ``rotation`` (4,) quaternion ``x, y, z, w``.
    """

    stamp_ns: int
    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def encode_tf(transforms: Sequence[Transform]) -> bytes:
    """``tf2_msgs/msg/TFMessage`` with ``transforms`` (``/tf`` and ``/tf_static``)."""
    w = CdrWriter()
    w.u32(len(transforms))
    for t in transforms:
        w.header(t.stamp_ns, t.parent)
        w.string(t.child)
        w.float64s(_7D, (*t.translation, *t.rotation))
    return w.getvalue()


def encode_occupancy_grid(
    stamp_ns: int,
    frame_id: str,
    resolution: float,
    origin: Sequence[float],
    origin_orientation: Sequence[float],
    cells: np.ndarray,
    map_load_ns: int = 0,
) -> bytes:
    """``nav_msgs/msg/OccupancyGrid``.

    Parameters
    ----------
    resolution : float
        Cell size [m/cell] (a ``float32`` field).
    origin : (3,) [m]; origin_orientation : (4,) quaternion
        Pose of cell (0, 0)'s corner.
    cells : ndarray of int8, shape (height, width)
        Occupancy 0..100, -1 unknown; row 0 is the lowest y (row-major, as ROS).
    """
    grid = np.asarray(cells)
    if grid.ndim != 2:
        raise ValueError(f"cells must be 2-D (height, width), got shape {grid.shape}")
    h, wd = grid.shape
    w = CdrWriter()
    w.header(stamp_ns, frame_id)
    w.align(4)
    w.buf += _STAMP.pack(*split_stamp(map_load_ns))
    w.buf += _F2U.pack(resolution, wd, h)
    _pose(w, origin, origin_orientation)
    w.bytes_seq(np.ascontiguousarray(grid, dtype=np.int8).tobytes())
    return w.getvalue()


@dataclass(frozen=True, eq=False)
class MarkerSpec:
    """The fields of a ``visualization_msgs/Marker`` that sqpnav sets (others: zero/empty).

    Attributes
    ----------
    ns : str
        Namespace.
    id : int
        Id within the namespace.
    type : int
        Marker type (``ARROW = 0``, ``CYLINDER = 3``, ``LINE_STRIP = 4``, ``LINE_LIST = 5``, ...).
    position : (3,) [m]; orientation : (4,) quaternion ``x, y, z, w``
    scale : (3,) [m]
    color : (4,) RGBA in [0, 1] (``float32``)
    points : ndarray, shape (P, 3), optional
        [m] (LINE_STRIP, LINE_LIST, ARROW with start and end, ...).
    action : int
        ``ADD = 0``, ``DELETE = 2``, ``DELETEALL = 3``.
    text : str
    lifetime_ns : int
        0 = forever.
    """

    ns: str
    id: int
    type: int
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    points: FloatArray | None = field(default=None)
    action: int = 0
    text: str = ""
    lifetime_ns: int = 0


def _marker_tails() -> tuple[bytes, tuple[bytes, ...]]:
    """Constant encoded runs of a Marker.

    ``colors`` .. ``uv_coordinates`` (from a 4-aligned offset) and ``mesh_resource`` ..
    ``mesh_use_embedded_materials`` per offset mod 4.
    """
    w = CdrWriter()
    w.u32(0)  # colors
    w.string("")  # texture_resource
    w.header(0, "")  # texture: sensor_msgs/CompressedImage header
    w.string("")  # texture.format
    w.u32(0)  # texture.data
    w.u32(0)  # uv_coordinates
    mid = bytes(w.buf[4:])
    ends = []
    for shift in range(4):
        e = CdrWriter()
        e.buf += bytes(shift)
        e.string("")  # mesh_resource
        e.string("")  # mesh_file.filename
        e.u32(0)  # mesh_file.data
        e.boolean(False)  # mesh_use_embedded_materials
        ends.append(bytes(e.buf[4 + shift :]))
    return mid, tuple(ends)


_MARKER_MID, _MARKER_ENDS = _marker_tails()
_10D = struct.Struct("<10d")
_COLOR_LIFE = struct.Struct("<4fiI?")  # color, lifetime, frame_locked


def encode_marker_array(stamp_ns: int, frame_id: str, markers: Sequence[MarkerSpec]) -> bytes:
    """``visualization_msgs/msg/MarkerArray``, every marker stamped ``stamp_ns`` in ``frame_id``.

    Fields sqpnav does not set (``colors``, ``texture*``, ``uv_coordinates``,
    ``mesh_*``, ``frame_locked``) are written empty/false.
    """
    buf = bytearray(_HEADER)
    buf += _U32.pack(len(markers))
    frame = frame_id.encode()
    head = _STAMP.pack(*split_stamp(stamp_ns)) + _U32.pack(len(frame) + 1) + frame + b"\x00"
    ns_fields: dict[str, bytes] = {}
    for m in markers:
        buf += bytes(-(len(buf) - 4) % 4)
        buf += head
        ns = ns_fields.get(m.ns)
        if ns is None:
            raw = m.ns.encode()
            ns = ns_fields[m.ns] = _U32.pack(len(raw) + 1) + raw + b"\x00"
        buf += bytes(-(len(buf) - 4) % 4)
        buf += ns
        buf += bytes(-(len(buf) - 4) % 4)
        buf += _3I.pack(m.id, m.type, m.action)
        buf += bytes(-(len(buf) - 4) % 8)
        buf += _10D.pack(*m.position, *m.orientation, *m.scale)
        buf += _COLOR_LIFE.pack(*m.color, *split_stamp(m.lifetime_ns), False)
        buf += bytes(-(len(buf) - 4) % 4)
        pts = m.points
        if pts is None or pts.shape[0] == 0:
            buf += _U32.pack(0)
        else:
            buf += _U32.pack(int(pts.shape[0]))
            buf += bytes(-(len(buf) - 4) % 8)
            buf += np.ascontiguousarray(pts, dtype="<f8").tobytes()
        buf += bytes(-(len(buf) - 4) % 4)
        buf += _MARKER_MID
        if m.text:
            raw = m.text.encode()
            buf += bytes(-(len(buf) - 4) % 4)
            buf += _U32.pack(len(raw) + 1) + raw + b"\x00"
        else:
            buf += bytes(-(len(buf) - 4) % 4)
            buf += b"\x01\x00\x00\x00\x00"
        buf += _MARKER_ENDS[(len(buf) - 4) % 4]
    return bytes(buf)
