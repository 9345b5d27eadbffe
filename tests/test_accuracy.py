"""The accuracy bar of the kernel issue, on many random points: slow (minutes of scipy).

pytest -m slow tests/test_accuracy.py
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

from check_accuracy import check  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize(
    ("setting", "points"), [("point-second", 2000), ("rod-either", 1000), ("point-first", 1000)]
)
def test_kernel_meets_the_accuracy_bar(setting, points):
    result = check(setting, points, seed=1, workers=2, cache=None)
    # Same verdict and flip time within 0.01 s on >= 99.9 % of the well-conditioned points.
    assert result["rate"] >= 0.999, result
