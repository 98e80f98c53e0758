"""BVH (Biovision hierarchy) reader and forward kinematics of its skeleton.

A BVH file has a ``HIERARCHY`` section (``ROOT`` / ``JOINT`` / ``End Site``
blocks with ``OFFSET`` and ``CHANNELS``) and a ``MOTION`` section
(``Frames:``, ``Frame Time:``, then one line of channel values per frame).

Meaning used here (the usual one, as Blender, MotionBuilder and the CMU and
Bandai files use it):

- A joint's local rotation is the product of its rotation channels in the
  order they are listed, intrinsic: ``R = R_first @ R_second @ R_third``
  (``CHANNELS 3 Zrotation Xrotation Yrotation`` gives ``Rz @ Rx @ Ry``),
  angles in degrees, right-handed elementary rotations.
- A joint's local translation is its ``OFFSET``; a position channel
  (``Xposition`` etc.), on the root or any other joint, replaces the offset
  on that axis (the Bandai files repeat the offsets in their position
  channels, which only this reading keeps at the right bone lengths).
- World: ``R_world[j] = R_world[parent] @ R_local[j]`` and
  ``p_world[j] = p_world[parent] + R_world[parent] @ t_local[j]``.
- An ``End Site`` is a point (no channels) named ``<parent>_End``.

Units are the file's; nothing is scaled or re-axed here (see ``retarget``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stratapose.errors import InputError

__all__ = ["Bvh", "BvhError", "read_bvh", "parse_bvh", "euler_matrices"]

_CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


class BvhError(InputError):
    """A BVH file is malformed; the message names the file and line."""


def euler_matrices(angles_deg: np.ndarray, axes: str) -> np.ndarray:
    """Intrinsic Euler rotation matrices, vectorised over frames.

    Parameters
    ----------
    angles_deg : (F, K) array
        Angles in degrees, one column per axis in ``axes``.
    axes : str
        K letters from ``"XYZ"``, first to last as the channels list them.

    Returns
    -------
    (F, 3, 3) array
        ``R = R_axes[0](a0) @ R_axes[1](a1) @ ...`` (identity when K = 0).
    """
    angles = np.deg2rad(np.asarray(angles_deg, dtype=float))
    n = angles.shape[0]
    out = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    for k, axis in enumerate(axes):
        c, s = np.cos(angles[:, k]), np.sin(angles[:, k])
        m = np.zeros((n, 3, 3))
        i = "XYZ".index(axis)
        j, l = (i + 1) % 3, (i + 2) % 3
        m[:, i, i] = 1.0
        m[:, j, j] = c
        m[:, l, l] = c
        m[:, j, l] = -s
        m[:, l, j] = s
        out = out @ m
    return out


@dataclass(frozen=True)
class Bvh:
    """A parsed BVH file.

    Attributes
    ----------
    path : str
        Where it came from (``"<string>"`` for text).
    names : tuple of str, (J,)
        Joints in file order, end sites included (named ``<parent>_End``).
    parents : (J,) int array
        Index of each joint's parent, -1 for the root.
    offsets : (J, 3) array
        OFFSET of each joint, file units.
    channels : tuple of tuple of str, (J,)
        Channel names of each joint in file order (empty for end sites).
    channel_start : (J,) int array
        Column of each joint's first channel in ``motion``.
    motion : (F, C) array
        Channel values per frame (degrees, file units).
    frame_time : float
        Seconds per frame.
    end_sites : (J,) bool array
        Which entries of ``names`` are end sites.
    """

    path: str
    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    channel_start: np.ndarray
    motion: np.ndarray
    frame_time: float
    end_sites: np.ndarray

    @property
    def fps(self) -> float:
        """Frames per second, ``1 / frame_time``, snapped to the nearest integer
        when within 0.01 % of it (files write 1/120 s as ``.0083333``)."""
        fps = 1.0 / self.frame_time
        r = round(fps)
        return float(r) if r > 0 and abs(fps - r) <= 1e-4 * r else fps

    @property
    def num_frames(self) -> int:
        return int(self.motion.shape[0])

    def index(self, name: str) -> int:
        """Index of a joint by name; ``KeyError`` naming the file otherwise."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.path}: no joint named {name!r}") from None

    def local_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Local rotations (F, J, 3, 3) and translations (F, J, 3) of every joint."""
        f, j = self.num_frames, len(self.names)
        rot = np.empty((f, j, 3, 3))
        trans = np.broadcast_to(self.offsets, (f, j, 3)).copy()
        for k, chans in enumerate(self.channels):
            start = int(self.channel_start[k])
            axes, cols = "", []
            for c, name in enumerate(chans):
                if name.endswith("position"):
                    trans[:, k, "XYZ".index(name[0])] = self.motion[:, start + c]
                else:
                    axes += name[0]
                    cols.append(start + c)
            rot[:, k] = euler_matrices(self.motion[:, cols], axes)
        return rot, trans

    def world_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (F, J, 3, 3) and positions (F, J, 3) of every joint."""
        rot, trans = self.local_transforms()
        wrot = np.empty_like(rot)
        wpos = np.empty_like(trans)
        for k, p in enumerate(self.parents):
            if p < 0:
                wrot[:, k] = rot[:, k]
                wpos[:, k] = trans[:, k]
            else:
                wrot[:, k] = wrot[:, p] @ rot[:, k]
                wpos[:, k] = wpos[:, p] + np.einsum("fab,fb->fa", wrot[:, p], trans[:, k])
        return wrot, wpos

    def world_positions(self) -> np.ndarray:
        """World positions (F, J, 3) of every joint and end site, file units and axes."""
        return self.world_transforms()[1]


class _Tokens:
    """Whitespace tokens of the hierarchy with their line numbers."""

    def __init__(self, lines: list[str], path: str):
        self.items: list[tuple[str, int]] = []
        self.path = path
        for no, line in enumerate(lines, start=1):
            for tok in line.split():
                self.items.append((tok, no))
            if line.split()[:1] == ["MOTION"]:
                break
        self.pos = 0

    def error(self, msg: str, line: int | None = None) -> BvhError:
        if line is None:
            line = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1
        return BvhError(f"{self.path}, line {line}: {msg}")

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(f"file ends where {what} was expected")
        tok = self.items[self.pos]
        self.pos += 1
        return tok

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok != word:
            raise self.error(f"expected {word!r}, got {tok!r}", line)
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            return float(tok)
        except ValueError:
            raise self.error(f"expected a number for {what}, got {tok!r}", line) from None


def _parse_joint(tk: _Tokens, name: str, parent: int, out: dict, is_end: bool = False) -> None:
    index = len(out["names"])
    if name in out["names"]:
        raise tk.error(f"joint name {name!r} appears twice")
    out["names"].append(name)
    out["parents"].append(parent)
    tk.expect("{")
    tk.expect("OFFSET")
    out["offsets"].append([tk.number(f"the OFFSET of {name}") for _ in range(3)])
    chans: tuple[str, ...] = ()
    out["channels"].append(chans)
    out["start"].append(out["count"])
    out["end"].append(is_end)
    while True:
        tok, line = tk.next(f"'}}' closing {name}")
        if tok == "}":
            return
        if tok == "CHANNELS" and not is_end:
            if chans:
                raise tk.error(f"second CHANNELS line in {name}", line)
            n = tk.number(f"the channel count of {name}")
            if n != int(n) or n < 0 or n > 6:
                raise tk.error(f"channel count of {name} must be 0..6, got {n:g}", line)
            chans = tuple(tk.next(f"a channel name of {name}")[0] for _ in range(int(n)))
            bad = [c for c in chans if c not in _CHANNEL_NAMES]
            if bad or len(set(chans)) != len(chans):
                raise tk.error(
                    f"channels of {name} must be distinct names from {', '.join(_CHANNEL_NAMES)}; "
                    f"got {' '.join(chans)}",
                    line,
                )
            out["channels"][index] = chans
            out["count"] += len(chans)
        elif tok == "JOINT" and not is_end:
            child, _ = tk.next("a joint name")
            _parse_joint(tk, child, index, out)
        elif tok == "End" and not is_end:
            tk.expect("Site")
            _parse_joint(tk, name + "_End", index, out, is_end=True)
        else:
            where = "an End Site" if is_end else f"joint {name}"
            raise tk.error(f"unexpected {tok!r} in {where} (expected CHANNELS, JOINT, End Site or '}}')", line)


def parse_bvh(text: str, path: str = "<string>") -> Bvh:
    """Parse BVH text.

    Parameters
    ----------
    text : str
        The whole file.
    path : str
        Name used in error messages.

    Returns
    -------
    Bvh

    Raises
    ------
    BvhError
        For malformed input, naming ``path`` and the line.
    """
    lines = text.splitlines()
    tk = _Tokens(lines, path)
    tk.expect("HIERARCHY")
    tk.expect("ROOT")
    root, _ = tk.next("the root name")
    out: dict = {"names": [], "parents": [], "offsets": [], "channels": [], "start": [], "end": [], "count": 0}
    _parse_joint(tk, root, -1, out)
    tok, line = tk.next("MOTION")
    if tok != "MOTION":
        raise tk.error(f"expected MOTION after the root's closing '}}', got {tok!r} (only one ROOT is supported)", line)
    motion_line = line  # 1-based line of MOTION
    rest = [(no, ln) for no, ln in enumerate(lines[motion_line:], start=motion_line + 1) if ln.strip()]

    def header(k: int, label: str, cast):
        if k >= len(rest):
            raise BvhError(f"{path}, line {len(lines)}: file ends where '{label}' was expected")
        no, ln = rest[k]
        if not ln.strip().startswith(label):
            raise BvhError(f"{path}, line {no}: expected '{label} <value>', got {ln.strip()[:60]!r}")
        try:
            return cast(ln.strip()[len(label):].strip()), no
        except ValueError:
            raise BvhError(f"{path}, line {no}: bad value in {ln.strip()[:60]!r}") from None

    frames, no_f = header(0, "Frames:", int)
    frame_time, no_t = header(1, "Frame Time:", float)
    if frames < 1:
        raise BvhError(f"{path}, line {no_f}: expected at least 1 frame, got {frames}")
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise BvhError(f"{path}, line {no_t}: Frame Time must be positive, got {frame_time}")
    data = rest[2:]
    if len(data) != frames:
        last = f" (to line {data[-1][0]})" if data else ""
        raise BvhError(f"{path}, line {no_f}: 'Frames: {frames}' but {len(data)} lines of motion follow{last}")
    width = out["count"]
    for no, ln in data:
        n = len(ln.split())
        if n != width:
            raise BvhError(f"{path}, line {no}: expected {width} channel values (as CHANNELS declare), got {n}")
    try:
        motion = np.array(" ".join(ln for _, ln in data).split(), dtype=float).reshape(frames, width)
    except ValueError:
        for no, ln in data:
            try:
                np.array(ln.split(), dtype=float)
            except ValueError:
                raise BvhError(f"{path}, line {no}: channel values must be numbers") from None
        raise
    if not np.all(np.isfinite(motion)):
        no = data[int(np.nonzero(~np.isfinite(motion).all(axis=1))[0][0])][0]
        raise BvhError(f"{path}, line {no}: channel values must be finite")
    return Bvh(
        path=path,
        names=tuple(out["names"]),
        parents=np.array(out["parents"], dtype=int),
        offsets=np.array(out["offsets"], dtype=float),
        channels=tuple(out["channels"]),
        channel_start=np.array(out["start"], dtype=int),
        motion=motion,
        frame_time=float(frame_time),
        end_sites=np.array(out["end"], dtype=bool),
    )


def read_bvh(path: str | Path) -> Bvh:
    """Read a BVH file (see :func:`parse_bvh`); a missing file is a ``BvhError``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise BvhError(f"{p}: cannot read BVH file ({exc.strerror})") from None
    return parse_bvh(text, str(p))
