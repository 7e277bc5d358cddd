"""numpy array types for annotations, by element type (shapes go in the docstrings)."""
from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

#: an array of floats (float64 in practice; numpy's own results are typed as any floating kind):
#: joint readings, poses, Jacobians
FloatArray = npt.NDArray[np.floating[Any]]
#: an array of bools: masks (active joints, poses that converged)
BoolArray = npt.NDArray[np.bool_]
#: an array of platform integers: indices
IntArray = npt.NDArray[np.intp]

__all__ = ["FloatArray", "BoolArray", "IntArray"]
