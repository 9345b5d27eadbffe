"""The flip rules dpfractal knows and each one's default tolerance.

Numba-free, so that a job's result spec (its hash, which `status` prints) names its tolerances
without loading the compiler; kernels/flips.py uses them.
"""

__all__ = ["DEFAULT_TOLERANCE", "PENDULUMS", "default_tolerance", "watched"]

PENDULUMS = ("second", "first", "either")

# Default rtol = atol per watched pendulum, for Verner's 7(6) pair with its interpolant
# (docs/explanation/accuracy.md; measured by scripts/check_accuracy.py against scipy's DOP853,
# kernel 2.2.0; 2.3.0 agrees on every well-conditioned sample point at them too): at the
# default every well-conditioned reference point agrees, and at twice the default the bar (99.9 %)
# still holds. The second pendulum agreed on 1974/1974 well-conditioned seed points up to 6e-9,
# 1973 at 8e-9 and 1972 (under the bar) at 1e-8; the first, far more sensitive to integration
# error, on 687/687 up to 2e-9 and 685 at 3e-9; the rod's `either` over 100 s, the most
# demanding, on 999/999 up to 2e-10, 998 (the bar's edge) at 3e-10 and 997 at 5e-10. The first's
# 1e-10 also keeps a late (18.7 s) rod flip within 1e-4 s of the reference (tests/test_flips.py;
# 1.6e-4 at 3e-10).
DEFAULT_TOLERANCE = {"second": 4e-9, "first": 1e-10, "either": 1e-10}


def default_tolerance(pendulum: str) -> float:
    """The default rtol (= atol) of `flip_times` for a flip rule."""
    watched(pendulum)
    return DEFAULT_TOLERANCE[pendulum]


def watched(pendulum: str) -> tuple[bool, bool]:
    """(first watched, second watched) for a flip rule, or ValueError."""
    if pendulum not in PENDULUMS:
        raise ValueError(f"pendulum: expected one of {PENDULUMS}, got {pendulum!r}")
    return pendulum in ("first", "either"), pendulum in ("second", "either")
