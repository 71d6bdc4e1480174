"""Read-only arrays for the frozen design tables of the model and the controllers.

Every design (:class:`~softwrist.model.compiled.CompiledWrist`,
:class:`~softwrist.control.allocation.TendonAllocator`, the MPCs, the observer and the
controllers) keeps the numbers its step computes with in one public frozen dataclass, its
``table``; the arrays in it are made read-only here, so neither a caller nor the exporter can
change what the step computes with behind its back.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["frozen_array"]


def frozen_array(values: ArrayLike, dtype: type = float) -> NDArray:
    """A read-only, C-contiguous copy of ``values`` (any shape) as ``dtype``.

    Writing to the result raises ``ValueError`` (``flags.writeable`` is False).
    """
    out: NDArray = np.array(values, dtype=dtype, order="C", copy=True)
    out.flags.writeable = False
    return out
