"""An N x 3 point cloud saved with ``numpy.save`` (the original rig's ``pc-*.npy``),
read without pickle."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dough_framework.types import FloatArray


def read_points(path: Path) -> FloatArray:
    """The N x 3 cloud in ``path`` as float64; ``ValueError`` saying what is wrong with
    its contents (an ``OSError`` when it cannot be opened)."""
    try:
        points = np.load(path, allow_pickle=False)
    except EOFError:
        raise ValueError("is empty: no numpy .npy array in it") from None
    except ValueError as exc:
        if "pickle" in str(exc):  # numpy suggests unpickling it: data files never are
            raise ValueError(
                "is not a numpy .npy array of numbers (numpy takes it for pickled objects, "
                "which are never loaded; save the cloud with numpy.save)"
            ) from None
        raise ValueError(f"is not a numpy .npy array: {exc}") from None
    if not isinstance(points, np.ndarray) or points.dtype.fields or points.dtype.kind not in "fiu":
        dtype = getattr(points, "dtype", type(points).__name__)
        raise ValueError(
            f"holds {dtype} values; it must be an N x 3 array of numbers "
            "(x, y, z in metres, camera frame)"
        )
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"has shape {points.shape}; it must be N x 3")
    return np.asarray(points, dtype=np.float64)
