"""Input checks at the library's boundary: shapes, finiteness, clear ValueErrors."""

from __future__ import annotations

import numpy as np

from .joints import N_JOINTS


def _check_finite(arr: np.ndarray, name: str) -> None:
    """Raise ValueError naming ``name`` and the index (in ``arr``'s own shape) of the first
    NaN or infinity: ``(2,)`` in a vector, ``(1, 3)`` in a batch."""
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}: holds NaN or infinite values (first at index {tuple(int(i) for i in bad[0])})")


def joint_array(value, name: str = "q", *, allow_batch: bool = True) -> tuple[np.ndarray, bool]:
    """Convert ``value`` to a float array of shape (N, 6): the one check of a joint vector.

    Returns ``(array (N, 6), batched)`` where ``batched`` says the input had a leading
    batch axis (so results keep it); with ``allow_batch=False`` only (6,) is accepted and
    ``array[0]`` is the vector. Raises ValueError naming ``name`` on a wrong shape (a
    wrong count of values), a non-numeric value, NaN or infinity.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: expected numbers, got {type(value).__name__} ({err})") from err
    if arr.ndim == 1:
        if arr.shape[0] != N_JOINTS:
            raise ValueError(f"{name}: expected shape ({N_JOINTS},), got {arr.shape} "
                             f"({arr.shape[0]} values for {N_JOINTS} joints)")
        batched = False
    elif arr.ndim == 2 and allow_batch:
        if arr.shape[1] != N_JOINTS:
            raise ValueError(f"{name}: expected shape (N, {N_JOINTS}), got {arr.shape}")
        batched = True
    else:
        expected = f"({N_JOINTS},) or (N, {N_JOINTS})" if allow_batch else f"({N_JOINTS},)"
        raise ValueError(f"{name}: expected shape {expected}, got {arr.shape}")
    _check_finite(arr, name)  # before the batch axis is added: the index is the caller's
    return (arr if batched else arr[None, :]), batched


def joint_vector(value, name: str = "q") -> np.ndarray:
    """``value`` as one finite joint vector, a float array (6,): ``joint_array`` without a batch axis."""
    return joint_array(value, name, allow_batch=False)[0][0]


def matching_batch(q: np.ndarray, other: np.ndarray, name: str) -> np.ndarray:
    """Broadcast ``other`` (1, 6) to ``q``'s batch (N, 6), or raise naming the mismatch."""
    if other.shape[0] == q.shape[0]:
        return other
    if other.shape[0] == 1:
        return np.broadcast_to(other, q.shape)
    if q.shape[0] == 1:
        return other
    raise ValueError(f"{name}: batch of {other.shape[0]} does not match q's batch of {q.shape[0]}")


def vector3(value, name: str) -> np.ndarray:
    """A finite (3,) float vector, or ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: expected 3 numbers ({err})") from err
    if arr.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,), got {arr.shape}")
    _check_finite(arr, name)
    return arr


def rotation_matrix(value, name: str = "R") -> np.ndarray:
    """A finite (..., 3, 3) float array, or ValueError naming ``name``."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim < 2 or arr.shape[-2:] != (3, 3):
        raise ValueError(f"{name}: expected shape (3, 3) or (N, 3, 3), got {arr.shape}")
    _check_finite(arr, name)
    return arr


def positive_number(value, name: str, *, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0 (>= 0 with ``allow_zero``), or ValueError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: expected a number, got {value!r}") from err
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name}: must be a {kind} finite number, got {value!r}")
    return v
