"""Validation of arrays handed to the cue backends.

A float64 array bound to a ``float*`` kernel argument is read as garbage without any error,
and a non-contiguous one is read in the wrong order, so every array is checked on every
upload: dtype, C-contiguity and shape, with an error naming the array.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stratapose.errors import InputError


def check_array(
    name: str,
    array: object,
    dtype: type | np.dtype,
    shape: Sequence[int | None] | None = None,
) -> np.ndarray:
    """Return ``array`` unchanged after checking it, or raise :class:`InputError`.

    Parameters
    ----------
    name
        Name used in the message (e.g. ``"transforms"``).
    array
        The array to check; it must already be a :class:`numpy.ndarray`.
    dtype
        Required dtype (no conversion is made: a float64 array for a float32 slot is an error).
    shape
        Required shape; ``None`` entries accept any length on that axis.

    Returns
    -------
    numpy.ndarray
        The same object.
    """
    want = np.dtype(dtype)
    if not isinstance(array, np.ndarray):
        raise InputError(f"{name}: expected a numpy array of {want}, got {type(array).__name__}")
    if array.dtype != want:
        raise InputError(f"{name}: expected dtype {want}, got {array.dtype}")
    if shape is not None:
        ok = array.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, array.shape))
        if not ok:
            expected = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise InputError(f"{name}: expected shape {expected}, got {tuple(array.shape)}")
    if not array.flags.c_contiguous:
        raise InputError(f"{name}: expected a C-contiguous array, got a non-contiguous view "
                         f"(strides {array.strides}); pass np.ascontiguousarray(...)")
    return array
