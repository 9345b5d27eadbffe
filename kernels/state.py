"""The saved state of a flip-time lane: its fields and their mirror signs (no numba).

`flip_times(..., with_states=True)` hands back, per start, the state its lane had at the start
of its last accepted step; `continue_flips` goes on from it exactly. The lanes carry each arm as
(cos theta, sin theta, omega) and count its signed passages over the top (kernels/flip_core.py),
so a state holds the angles never wrapped (theta = atan2(sin, cos) + 2 pi turns, from which
the turns come back exactly) beside the cosines and sines themselves: after a step those are not
the cosine and sine of any double angle, so a state rebuilt from the angles would not go on bit
for bit. The angles, rates and accelerations keep the columns they had before kernel 2.3.0.

Saving the angle rather than the count of turns keeps the mirror exact: a count of 0 mirrored
by a sign is -0.0, which the lanes never hold, while an angle is (all but never) not zero.

Numba-free, so that the pipeline can name the fields at import without loading the compiler.
"""

STATE_FIELDS = (
    "t", "h", "theta1", "theta2", "omega1", "omega2", "alpha1", "alpha2", "cos1", "sin1", "cos2",
    "sin2",
)  # fmt: skip
# Under the mirror (th1, th2) -> (-th1, -th2): time, step and cosines stay, the rest flips.
MIRROR_SIGN = (1, 1, -1, -1, -1, -1, -1, -1, 1, -1, 1, -1)
# The units of the fields, in order (for the store's description).
UNITS = "s, s, rad, rad, rad/s, rad/s, rad/s^2, rad/s^2, 1, 1, 1, 1"
