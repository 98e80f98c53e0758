"""Zero-phase low-pass filtering of exported tracks (``stratapose export --smooth HZ``).

A second-order Butterworth low-pass (bilinear transform with the cut-off pre-warped) run
forwards and then backwards over each track, as ``scipy.signal.filtfilt`` does with its
defaults: odd extension of ``3 * 3 = 9`` samples at both ends, initial conditions of the
filter's steady state scaled by the first sample. The two passes cancel the phase (no lag)
and square the magnitude response: a fourth-order roll-off, -6 dB at ``HZ`` (the usual
"4th-order zero-lag Butterworth" of biomechanics). Gaps are never bridged: each run of
contiguous present frames is filtered on its own; a run shorter than 10 frames uses an
extension of its length minus one, and a single frame is left as it is.

``poses.jsonl`` is never changed: this filters copies of the tracks being exported.
"""

from __future__ import annotations

import math

import numpy as np

from stratapose.errors import InputError

__all__ = ["butterworth2", "filtfilt", "check_cutoff", "smooth_tracks", "runs"]

PADLEN = 9  # 3 * max(len(a), len(b)), scipy.signal.filtfilt's default


def check_cutoff(hz: float, fps: float) -> float:
    """``--smooth HZ`` must be in (0, fps / 2); returns it as a float."""
    try:
        hz = float(hz)
    except (TypeError, ValueError):
        raise InputError(f"--smooth: expected a frequency in Hz, got {hz!r}") from None
    if not (math.isfinite(hz) and 0.0 < hz < 0.5 * fps):
        raise InputError(f"--smooth {hz:g}: the cut-off must be above 0 and below the Nyquist frequency "
                         f"{0.5 * fps:g} Hz (half the scene's {fps:g} fps)")
    return hz


def butterworth2(hz: float, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``b (3,)``, ``a (3,)`` (``a[0] = 1``) of the 2nd-order Butterworth low-pass
    with cut-off ``hz`` at sampling rate ``fps``."""
    k = math.tan(math.pi * hz / fps)
    r2 = math.sqrt(2.0)
    norm = 1.0 / (1.0 + r2 * k + k * k)
    b0 = k * k * norm
    return (np.array([b0, 2.0 * b0, b0]),
            np.array([1.0, 2.0 * (k * k - 1.0) * norm, (1.0 - r2 * k + k * k) * norm]))


def _steady_state(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The transposed direct form's state (2,) for a constant unit input (``lfilter_zi``)."""
    y = b.sum() / a.sum()
    z1 = b[2] - a[2] * y
    return np.array([b[1] - a[1] * y + z1, z1])


def _lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Filter ``x (n, C)`` along axis 0 from state ``z (2, C)`` (transposed direct form II)."""
    y = np.empty_like(x)
    z0, z1 = z[0].copy(), z[1].copy()
    for i in range(x.shape[0]):
        xi = x[i]
        yi = b[0] * xi + z0
        z0 = b[1] * xi - a[1] * yi + z1
        z1 = b[2] * xi - a[2] * yi
        y[i] = yi
    return y


def filtfilt(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Forward-backward filtering of ``x (n, ...)`` along axis 0 (finite values)."""
    x = np.asarray(x, float)
    n = x.shape[0]
    if n < 2:
        return x.copy()
    flat = x.reshape(n, -1)
    pad = min(PADLEN, n - 1)
    ext = np.concatenate([2.0 * flat[0] - flat[1:pad + 1][::-1], flat, 2.0 * flat[-1] - flat[-2::-1][:pad]])
    zi = _steady_state(b, a)[:, None]
    y = _lfilter(b, a, ext, zi * ext[0])
    y = _lfilter(b, a, y[::-1], zi * y[-1])[::-1]
    return y[pad:pad + n].reshape(x.shape)


def runs(present: np.ndarray) -> list[slice]:
    """The runs of True in ``present (F,)`` as slices."""
    present = np.asarray(present, bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], present.astype(np.int8), [0]])))
    return [slice(int(s), int(e)) for s, e in zip(edges[::2], edges[1::2])]


def smooth_tracks(values: np.ndarray, present: np.ndarray, fps: float, hz: float) -> np.ndarray:
    """A filtered copy of ``values (F, ...)``: each run of ``present (F,)`` frames on its own,
    absent frames left as they are.

    Parameters
    ----------
    values : (F, ...) tracks, finite where present.
    present : (F,) bool.
    fps : the sampling rate; hz : the cut-off (see :func:`check_cutoff`).
    """
    hz = check_cutoff(hz, fps)
    b, a = butterworth2(hz, fps)
    out = np.array(values, float, copy=True)
    for run in runs(present):
        out[run] = filtfilt(b, a, out[run])
    return out
