"""Backend choice: the numba kernels of ``fast`` when numba imports, else None (numpy path).

``kernels()`` imports ``fast`` on first use (so ``import cea_arm_model`` stays light) and
remembers the answer. Set ``CEA_ARM_MODEL_NUMBA=0`` in the environment to force numpy.
``LazyKernel`` is how a module compiles its own kernels on first use (or finds there is
none).
"""

from __future__ import annotations

import os

import numpy as np

_UNSET = object()
_kernels = _UNSET


def kernels():
    """The ``fast`` module, or None when numba is missing or disabled."""
    global _kernels
    if _kernels is _UNSET:
        if os.environ.get("CEA_ARM_MODEL_NUMBA", "1") == "0":
            _kernels = None
        else:
            try:
                from . import fast
            except ImportError:  # numba not installed: numpy path
                _kernels = None
            else:
                _kernels = fast
    return _kernels


class LazyKernel:
    """A numba kernel built on its first call (compiled, or loaded from numba's disk cache),
    or None without numba: then the caller uses its numpy reference.

    ``build(fast, njit)`` makes it: ``fast`` is the ``fast`` module, ``njit`` is
    ``numba.njit(cache=True)``. It sets the module globals the kernel calls before
    compiling it (numba reads globals at compile time), and may run it once so that the
    compilation does not fall on the first real call. ``reset()`` forgets the result.
    """

    def __init__(self, build):
        self._build = build
        self._kernel = _UNSET
        self.__doc__ = build.__doc__

    def __call__(self):
        if self._kernel is _UNSET:
            fast = kernels()
            if fast is None:
                self._kernel = None
            else:
                import numba

                self._kernel = self._build(fast, numba.njit(cache=True))
        return self._kernel

    def reset(self) -> None:
        self._kernel = _UNSET


def kernel_array(x) -> np.ndarray:
    """``x`` as a float64, C-contiguous, writable ndarray: ``x`` itself when it already is one,
    else a copy. numba compiles a specialization per argument type, and an array's layout
    and read-only flag are part of its type: a read-only view (a slice of a table built from
    bytes) or a Fortran-ordered array reaching a kernel for the first time compiles it again,
    for seconds, inside the call (in a 1 kHz loop: a lockstep timeout). Kernels fed through
    this always get the types the set-up's warm-up compiled (``cea_arm_model.warmup``)."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.require(x, dtype=np.float64, requirements=("C", "W"))


def is_state(x) -> bool:
    """True for a float64 ndarray of shape (6,), the shape the single-state kernels take."""
    return type(x) is np.ndarray and x.shape == (6,) and x.dtype == np.float64
