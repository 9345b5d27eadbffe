"""Angles as people write them in configs and options: numbers or `pi`, `-pi/2`, `3*pi/4`."""

from __future__ import annotations

import math
import re
from typing import Any

__all__ = ["check_range", "parse_angle", "parse_range"]

# `pi`, `-pi`, `pi/2`, `2*pi`, `3*pi/4`, `-0.5*pi`: optional coefficient, pi, optional divisor.
_PI_EXPRESSION = re.compile(
    r"^(?P<sign>[+-])?\s*(?:(?P<coef>\d+(?:\.\d*)?|\.\d+)\s*\*\s*)?pi"
    r"(?:\s*/\s*(?P<div>\d+(?:\.\d*)?|\.\d+))?$"
)


def parse_angle(value: Any) -> float:
    """An angle in rad from a number or a string such as `pi`, `-pi/2` or `3*pi/4` (no eval)."""
    if isinstance(value, bool):
        raise ValueError("an angle must be a number or an expression like 'pi/2', not a boolean")
    if isinstance(value, int | float):
        angle = float(value)
    elif isinstance(value, str):
        text = value.strip().lower()
        match = _PI_EXPRESSION.match(text)
        if match:
            divisor = float(match["div"] or 1)
            if divisor == 0:
                raise ValueError(f"cannot divide by zero in angle {value!r}")
            angle = float(match["coef"] or 1) * math.pi / divisor
            angle = -angle if match["sign"] == "-" else angle
        else:
            try:
                angle = float(text)
            except ValueError:
                raise ValueError(
                    f"cannot read {value!r} as an angle; write a number or e.g. 'pi', '-pi/2', "
                    "'3*pi/4'"
                ) from None
    else:
        raise ValueError(f"an angle must be a number or a string, not {type(value).__name__}")
    if not math.isfinite(angle):
        raise ValueError(f"angle {value!r} is not finite")
    return angle


def parse_range(value: Any) -> tuple[float, float]:
    """(low, high) in rad from a list of two angles."""
    if isinstance(value, list | tuple) and len(value) == 2:
        return (parse_angle(value[0]), parse_angle(value[1]))
    raise ValueError("a window must be a list of two angles [low, high]")


def check_range(window: tuple[float, float]) -> tuple[float, float]:
    """The range itself if it is a non-empty part of [-pi, pi], else ValueError."""
    low, high = window
    if not low < high:
        raise ValueError(f"the window [{low}, {high}] is empty or reversed; write [low, high]")
    # Cell centres must start strictly inside (-pi, pi): the kernel never wraps angles.
    if low < -math.pi or high > math.pi:
        raise ValueError(f"the window [{low}, {high}] must lie within [-pi, pi]")
    return window
