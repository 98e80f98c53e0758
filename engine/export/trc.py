"""TRC export (OpenSim, Pose2Sim): one file per person, ``<id>.trc``, the 15 joints as markers.

Tab-separated text in the layout OpenSim's marker tools and Pose2Sim read::

    PathFileType  4  (X/Y/Z)  alice.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    25.000000  25.000000  8  15  m  25.000000  1  8
    Frame#  Time  pelvis  <tab>  <tab>  thorax  ...
    <tab>  <tab>  X1  Y1  Z1  X2  Y2  Z2  ...
    (an empty line)
    1  0.000000  x  y  z  ...

``Frame#`` counts from 1 at the first exported frame; ``Time`` is the scene frame number
divided by the frame rate (so it matches the video's clock); the marker names are the
conventions' joint names. A frame in which the person is absent has empty cells for every
marker (OpenSim and Pose2Sim read them as missing). Numbers are written with 6 decimals.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stratapose.body.layout import JOINTS

__all__ = ["write_person"]


def write_person(track, frames: np.ndarray, joints: np.ndarray, fps: float, units: str, folder: Path) -> list[Path]:
    """Write ``<id>.trc`` into ``folder``.

    Parameters
    ----------
    frames : (F,) scene frame numbers; joints : (F, 15, 3) export coordinates, NaN where absent.
    """
    path = folder / f"{track.id}.trc"
    F, M = len(frames), len(JOINTS)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{fps:.6f}\t{fps:.6f}\t{F}\t{M}\t{units}\t{fps:.6f}\t1\t{F}",
        "Frame#\tTime\t" + "\t".join(f"{name}\t\t" for name in JOINTS),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, M + 1)),
        "",
    ]
    for k, f in enumerate(frames):
        cells = [str(k + 1), f"{f / fps:.6f}"]
        row = joints[k].reshape(-1)
        cells += ["" if not np.isfinite(v) else f"{v:.6f}" for v in row]
        lines.append("\t".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [path]
