"""C3D export: one file per person, ``<id>.c3d``, the 15 joints as 3D points.

Written with ``struct`` and NumPy after the C3D specification (c3d.org): 512-byte blocks,
Intel byte order (processor type 84), floating-point data (``POINT:SCALE`` = -1: the
coordinates are float32, the fourth word of each point is its residual word as a float).

- Block 1, the header: the parameter block (2), the key 0x50, the point count (15), no
  analog data, the first and last frame, the scale, the data block and the frame rate.
- Blocks 2..: the parameters. ``POINT``: ``USED`` (15), ``FRAMES``, ``DATA_START``,
  ``SCALE`` (-1.0), ``RATE`` (fps), ``UNITS`` (``--units``, default ``mm``), ``LABELS``
  (the conventions' joint names), ``DESCRIPTIONS`` (``<person> <joint>``), ``X_SCREEN`` and
  ``Y_SCREEN`` (``+X`` and the up axis, for viewers such as Mokka); ``ANALOG``: ``USED`` 0,
  ``RATE`` 0; ``SUBJECTS``: ``USED`` 1, ``NAMES`` (the person); ``MANUFACTURER``:
  ``COMPANY``, ``SOFTWARE``, ``VERSION_LABEL``.
- Then the data: per frame, per point ``x y z residual`` (float32). A point is missing
  (absent frames) with residual -1 and coordinates 0; a present point has residual 0 and
  no camera bits.

The header's frame numbers are 1-based: the first exported scene frame ``f`` is C3D frame
``f + 1`` (1 when the last frame would not fit the header's 16 bits). At most 32767 frames
(``POINT:FRAMES`` is a 16-bit integer): export longer takes in pieces with ``--frames``.
"""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import numpy as np

from stratapose import __version__
from stratapose.body.layout import JOINTS
from stratapose.errors import InputError

log = logging.getLogger("stratapose.export")

__all__ = ["write_person", "MAX_FRAMES"]

BLOCK = 512
MAX_FRAMES = 32767
INTEL = 84


def _param(name: str, group: int, kind: int, dims: tuple[int, ...], data: bytes, desc: str = "") -> bytes:
    """One parameter record; ``kind`` -1 char, 1 byte, 2 int16, 4 float. The offset to the
    next record is filled in by :func:`_section`."""
    body = struct.pack("<bB", kind, len(dims)) + bytes(dims) + data
    d = desc.encode("ascii")
    return struct.pack("<bb", len(name), group) + name.encode("ascii") + b"\0\0" + body + bytes([len(d)]) + d


def _group(name: str, gid: int, desc: str = "") -> bytes:
    d = desc.encode("ascii")
    return struct.pack("<bb", len(name), -gid) + name.encode("ascii") + b"\0\0" + bytes([len(d)]) + d


def _int(name: str, gid: int, value: int, desc: str = "") -> bytes:
    return _param(name, gid, 2, (), struct.pack("<h", value), desc)


def _float(name: str, gid: int, value: float, desc: str = "") -> bytes:
    return _param(name, gid, 4, (), struct.pack("<f", value), desc)


def _chars(name: str, gid: int, values: list[str], desc: str = "", array: bool = True) -> bytes:
    """A character parameter: one string (dims ``[len]``) or a column of strings padded with
    spaces (dims ``[width, count]``)."""
    if not array:
        s = values[0].encode("ascii")
        return _param(name, gid, -1, (len(s),), s, desc)
    width = max(1, max(len(v) for v in values))
    data = b"".join(v.encode("ascii").ljust(width, b" ") for v in values)
    return _param(name, gid, -1, (width, len(values)), data, desc)


def _section(records: list[bytes]) -> bytes:
    """Records chained by their offsets (the last one's is 0), in whole blocks, after the
    4-byte parameter header."""
    out = bytearray()
    for i, rec in enumerate(records):
        n = abs(struct.unpack("<b", rec[:1])[0])
        at = 2 + n  # the offset word follows the name
        rec = bytearray(rec)
        rec[at:at + 2] = struct.pack("<h", 0 if i == len(records) - 1 else len(rec) - at)
        out += rec
    blocks = -(-(4 + len(out)) // BLOCK)
    return (bytes([1, 0x50, blocks, INTEL]) + bytes(out)).ljust(blocks * BLOCK, b"\0")


def write_person(track, frames: np.ndarray, joints: np.ndarray, fps: float, units: str, up: str | None,
                 folder: Path) -> list[Path]:
    """Write ``<id>.c3d`` into ``folder``.

    Parameters
    ----------
    frames : (F,) scene frame numbers; joints : (F, 15, 3) export coordinates, NaN where absent.
    up : the export's up axis (``"y"``, ``"z"``, or None: the world frame, Z-up assumed for
        the viewer hint unless the scene says otherwise).
    """
    F, M = len(frames), len(JOINTS)
    if F > MAX_FRAMES:
        raise InputError(f"--format c3d: {F} frames; a C3D file holds at most {MAX_FRAMES} here: export pieces "
                         f"with --frames A:B")
    first = int(frames[0]) + 1
    if first + F - 1 > 65535:
        log.warning("C3D frame numbers start at 1: scene frame %d does not fit the header", int(frames[-1]))
        first = 1
    points = np.zeros((F, M, 4), np.float32)
    present = np.all(np.isfinite(joints), axis=-1)
    points[..., :3] = np.where(present[..., None], joints, 0.0)
    points[..., 3] = np.where(present, 0.0, -1.0)
    ups = (up or "z").upper()

    def records(data_start: int) -> list[bytes]:
        return [
            _group("POINT", 1, "3D point data"),
            _int("USED", 1, M, "number of points"),
            _int("FRAMES", 1, F, "number of frames"),
            _int("DATA_START", 1, data_start, "first block of the data"),
            _float("SCALE", 1, -1.0, "negative: floating-point data"),
            _float("RATE", 1, float(fps), "frames per second"),
            _chars("UNITS", 1, [units], "point units", array=False),
            _chars("LABELS", 1, list(JOINTS), "joint names"),
            _chars("DESCRIPTIONS", 1, [f"{track.id} {j}" for j in JOINTS], "person and joint"),
            _chars("X_SCREEN", 1, ["+X"], "horizontal screen axis", array=False),
            _chars("Y_SCREEN", 1, [f"+{ups}"], "vertical screen axis", array=False),
            _group("ANALOG", 2, "analog data"),
            _int("USED", 2, 0, "no analog channels"),
            _float("RATE", 2, 0.0, "no analog channels"),
            _group("SUBJECTS", 3, "tracked people"),
            _int("USED", 3, 1, "one person per file"),
            _chars("NAMES", 3, [track.id], "the person id"),
            _group("MANUFACTURER", 4, "writer"),
            _chars("COMPANY", 4, ["stratapose"], array=False),
            _chars("SOFTWARE", 4, ["stratapose export"], array=False),
            _chars("VERSION_LABEL", 4, [__version__], array=False),
        ]

    params = _section(records(0))
    data_start = 2 + len(params) // BLOCK
    params = _section(records(data_start))
    header = struct.pack("<BBHHHHHfHHf", 2, 0x50, M, 0, first, first + F - 1, 0, -1.0, data_start, 0, float(fps))
    header = header.ljust(BLOCK, b"\0")
    data = points.astype("<f4").tobytes()
    data = data.ljust(-(-len(data) // BLOCK) * BLOCK, b"\0")
    path = folder / f"{track.id}.c3d"
    path.write_bytes(header + params + data)
    return [path]
