"""Starting angles: validated arrays, and one representative per mirror pair."""

import numpy as np
import numpy.typing as npt


def as_angles(
    theta1: npt.ArrayLike, theta2: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Two equal-length 1-D float64 arrays of finite angles (rad), or ValueError."""
    a = np.ascontiguousarray(theta1, dtype=np.float64)
    b = np.ascontiguousarray(theta2, dtype=np.float64)
    for name, arr in (("theta1", a), ("theta2", b)):
        if arr.ndim != 1:
            raise ValueError(f"{name}: expected a 1-D array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: angles must be finite (found NaN or inf)")
    if a.shape != b.shape:
        raise ValueError(f"theta1, theta2: lengths differ ({a.shape[0]} != {b.shape[0]})")
    return a, b


def mirror_unique(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.intp]]:
    """Representatives of the points up to (a, b) -> (-a, -b), and the map back to all points.

    The flip time is mirror-symmetric bit for bit, so each pair is integrated once
    (tests/test_flips.py::test_mirror_symmetry_is_bit_exact).
    """
    flip = (a < 0) | ((a == 0) & (b < 0))
    key = np.where(flip, -a, a) + 1j * np.where(flip, -b, b)
    uniq, inverse = np.unique(key, return_inverse=True)
    return np.ascontiguousarray(uniq.real), np.ascontiguousarray(uniq.imag), inverse
