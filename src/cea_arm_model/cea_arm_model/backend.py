"""Backend choice: the numba kernels of ``fast`` when numba imports, else None (numpy path).

``kernels()`` imports ``fast`` on first use (so ``import cea_arm_model`` stays light) and
remembers the answer. Set ``CEA_ARM_MODEL_NUMBA=0`` in the environment to force numpy.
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


def is_state(x) -> bool:
    """True for a float64 ndarray of shape (6,), the shape the single-state kernels take."""
    return type(x) is np.ndarray and x.shape == (6,) and x.dtype == np.float64
