"""Index copies of the QP assembly, compiled (fancy indexing costs ≈10 µs a call in numpy)."""

from __future__ import annotations

import numpy as np

from sqpnav.kernels import jit

__all__ = ["scatter"]


@jit
def scatter(values: np.ndarray, position: np.ndarray, out: np.ndarray) -> None:
    """``out[position] = values`` for 1-D ``values`` and ``position`` of one length."""
    for i in range(values.shape[0]):
        out[position[i]] = values[i]
