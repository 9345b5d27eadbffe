import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from naive import scipy_flip

import kernels
from kernels.crossings import crossing
from kernels.dense_output import dense_value
from kernels.flip_core import LANES, flip_times_core
from kernels.state import MIRROR_SIGN

SEED = kernels.Pendulum(model="point", g=9.81, length=1.0, mass=1.0)
ROD = kernels.Pendulum(model="rod", g=1.0, length=1.0)
start = st.floats(min_value=-3.1, max_value=3.1)
starts = st.lists(st.tuples(start, start), min_size=1, max_size=3 * LANES)
TWO_PI = 2 * math.pi

CASES = {
    # name: (physics, flip rule, scipy's watched indices)
    "point-second": (SEED, dict(pendulum="second", t_max=8.0), (1,)),
    "point-first": (SEED, dict(pendulum="first", t_max=8.0), (0,)),
    "point-either": (SEED, dict(pendulum="either", t_max=8.0), (0, 1)),
    "rod-either": (ROD, dict(pendulum="either", t_max=25.0), (0, 1)),
    "rod-second": (ROD, dict(pendulum="second", t_max=25.0), (1,)),
    "rod-first": (ROD, dict(pendulum="first", t_max=25.0), (0,)),
    "point-second-2pi": (SEED, dict(pendulum="second", t_max=10.0, flip_angle=TWO_PI), (1,)),
    "point-first-2pi": (SEED, dict(pendulum="first", t_max=10.0, flip_angle=TWO_PI), (0,)),
    "rod-either-2pi": (ROD, dict(pendulum="either", t_max=30.0, flip_angle=TWO_PI), (0, 1)),
    "unequal-second": (
        kernels.Pendulum(mass2=0.5, length2=0.7),
        dict(pendulum="second", t_max=8.0),
        (1,),
    ),
}


def _outside_island(physics, kw, n, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-math.pi, math.pi, (2, 8 * n))
    keep = ~kernels.never_flips(a, b, physics, pendulum=kw["pendulum"])
    return a[keep][:n], b[keep][:n]


@pytest.mark.parametrize("case", sorted(CASES))
def test_agrees_with_scipy_dop853(case):
    physics, kw, watch = CASES[case]
    a, b = _outside_island(physics, kw, 8, seed=len(case))
    got = kernels.flip_times(a, b, physics, **kw)
    c = physics.coefficients()
    angle = kw.get("flip_angle", math.pi)
    checked = 0
    for i in range(a.size):
        ref, y12 = scipy_flip(a[i], b[i], c, kw["t_max"], watch, angle)
        tight, y13 = scipy_flip(a[i], b[i], c, kw["t_max"], watch, angle, 1e-13, 1e-14)
        if np.isinf(ref) != np.isinf(tight) or np.max(np.abs(y12 - y13)) > 1e-6:
            continue  # chaos-limited: the reference itself is not sure
        checked += 1
        if math.isinf(ref):
            assert math.isinf(got[i]), (a[i], b[i])
        else:
            # Well-conditioned flips are located far better than the 0.01 s bar (late flips of
            # sensitive trajectories carry ~1e-5 of accumulated integration error).
            assert got[i] == pytest.approx(ref, abs=1e-4), (a[i], b[i])
    assert checked >= 6


def _integrate_every_point(a, b, physics, kw, states=None):
    # The lane core on every point: no island shortcut, no mirror de-duplication.
    c = physics.coefficients()
    out = np.empty(a.size)
    states = np.empty((a.size, len(kernels.STATE_FIELDS))) if states is None else states
    no_start = np.empty((0, len(kernels.STATE_FIELDS)))
    tau = physics.time_scale()
    tol = kernels.default_tolerance(kw["pendulum"])
    watch1, watch2 = kw["pendulum"] != "second", kw["pendulum"] != "first"
    flip_times_core(
        np.ascontiguousarray(a), np.ascontiguousarray(b), out, states, no_start, c, kw["t_max"],
        watch1, watch2, kw.get("flip_angle", math.pi), tol, tol, 1e-2 * tau, 0.25 * tau,
        np.empty((0, 2), dtype=np.int64),
    )  # fmt: skip
    return out


@settings(max_examples=25, deadline=None)
@given(starts, st.sampled_from(["second", "first", "either"]))
def test_mirror_symmetry_is_bit_exact(points, pendulum):
    a, b = np.array(points).T
    kw = dict(t_max=6.0, pendulum=pendulum)
    # The core itself, not the wrapper: the wrapper integrates one point of each mirrored pair.
    mirrored = _integrate_every_point(-a, -b, SEED, kw)
    np.testing.assert_array_equal(mirrored, _integrate_every_point(a, b, SEED, kw))
    # ...and the wrapper's answer for both is that same value.
    both = kernels.flip_times(np.concatenate([a, -a]), np.concatenate([b, -b]), SEED, **kw)
    np.testing.assert_array_equal(both, np.concatenate([mirrored, mirrored]))


@settings(max_examples=10, deadline=None)
@given(starts, st.sampled_from([math.pi, TWO_PI]))
def test_the_mirror_starts_saved_state_is_the_mirror_image_to_the_bit(points, angle):
    # The pipeline writes a mirror tile's states as the sign-flipped states of its partner
    # (kernels.state.MIRROR_SIGN), so they must be what the lanes compute, zeros' signs and all
    # (cell centres are never exactly 0: at the equilibrium every field is a zero, signed).
    a, b = np.array([p for p in points if p[0] != 0.0 and p[1] != 0.0] or [(0.5, 2.5)]).T
    kw = dict(t_max=3.0, pendulum="either", flip_angle=angle)
    states, mirrored = (np.empty((a.size, len(kernels.STATE_FIELDS))) for _ in range(2))
    _integrate_every_point(a, b, SEED, kw, states)
    _integrate_every_point(-a, -b, SEED, kw, mirrored)
    signed = states * np.array(MIRROR_SIGN, dtype=np.float64)
    assert signed.tobytes() == mirrored.tobytes()


def test_the_saved_angles_count_the_turns_as_a_trajectory_does():
    # theta = atan2(sin, cos) + 2 pi turns in the saved state: the turns the lanes counted are
    # those of `simulate`'s never-wrapped angles at the state's time (short horizon, starts
    # that swing over the top several times; well-conditioned at both tolerances).
    rng = np.random.default_rng(8)
    a, b = rng.uniform(2.6, 3.1, (2, 40)) * rng.choice([-1.0, 1.0], (2, 40))
    _, states = kernels.flip_times(a, b, SEED, t_max=4.0, pendulum="first", flip_angle=TWO_PI,
                                   with_states=True, rtol=1e-12, atol=1e-12)  # fmt: skip
    kept = np.isfinite(states[:, 0])
    passes = 0
    for i in np.flatnonzero(kept):
        path = kernels.simulate(a[i], b[i], [states[i, 0]], SEED, rtol=1e-12, atol=1e-12)[0, 0]
        np.testing.assert_allclose(states[i, 2:4], path[:2], atol=1e-6)
        passes += int(abs(path[1]) > math.pi)
    assert kept.sum() >= 20 and passes >= 5  # second arms past the top, counted


@settings(max_examples=25, deadline=None)
@given(starts, st.randoms(use_true_random=False))
def test_result_is_independent_of_batch(points, rnd):
    a, b = np.array(points).T
    kw = dict(t_max=6.0, pendulum="either")
    whole = kernels.flip_times(a, b, SEED, **kw)
    order = list(range(a.size))
    rnd.shuffle(order)
    shuffled = kernels.flip_times(a[order], b[order], SEED, **kw)
    np.testing.assert_array_equal(shuffled, whole[order])
    alone = rnd.randrange(a.size)
    np.testing.assert_array_equal(
        kernels.flip_times(a[alone : alone + 1], b[alone : alone + 1], SEED, **kw),
        whole[alone : alone + 1],
    )


@settings(max_examples=20, deadline=None)
@given(starts, st.sampled_from(["point", "rod"]))
def test_either_is_the_earlier_of_first_and_second(points, model):
    a, b = np.array(points).T
    # One tolerance for all three (their defaults differ), so the trajectories are the same.
    physics = kernels.Pendulum(model=model)
    kw = dict(t_max=6.0, rtol=1e-10, atol=1e-10)
    first = kernels.flip_times(a, b, physics, pendulum="first", **kw)
    second = kernels.flip_times(a, b, physics, pendulum="second", **kw)
    np.testing.assert_array_equal(
        kernels.flip_times(a, b, physics, pendulum="either", **kw), np.minimum(first, second)
    )


@settings(max_examples=20, deadline=None)
@given(starts)
def test_a_full_turn_comes_after_passing_the_top(points):
    a, b = np.array(points).T
    over = kernels.flip_times(a, b, SEED, t_max=8.0)
    turn = kernels.flip_times(a, b, SEED, t_max=8.0, flip_angle=TWO_PI)
    assert np.all(turn >= over)
    assert np.all(np.isinf(over) <= np.isinf(turn))


@pytest.mark.parametrize("model", ["point", "rod"])
@pytest.mark.parametrize("pendulum", ["second", "first", "either"])
def test_island_points_never_flip_when_integrated(model, pendulum):
    # Bypass the wrapper's island shortcut: integrate island points near the boundary and check
    # that the dynamics (not the shortcut) keeps them from flipping.
    physics = kernels.Pendulum(model=model)
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-math.pi, math.pi, (2, 40000))
    margin = kernels.island_margin(a, b, physics, pendulum=pendulum)
    p = physics.coefficients()[3]
    near = kernels.never_flips(a, b, physics, pendulum=pendulum) & (margin < 0.05 * p)
    a, b = a[near][:LANES], b[near][:LANES]
    assert a.size == LANES
    out = _integrate_every_point(a, b, physics, dict(pendulum=pendulum, t_max=25.0))
    assert np.all(np.isinf(out))


def test_grazing_flip_inside_a_step():
    # theta(t) = top - k (t - tm)^2 pokes over pi by 1e-5 rad in the middle of one step of
    # h = 0.1 s while both ends are 0.025 rad below: the step's ends alone would miss it.
    h, k, tm = 0.1, 10.0, 0.05

    def parabola(top):
        # theta(s h) as the interpolant's coefficients of s^0 .. s^7
        return (top - k * tm**2, 2 * k * tm * h, -k * h * h, 0.0, 0.0, 0.0, 0.0, 0.0)

    c = parabola(math.pi + 1e-5)
    s = crossing(c, dense_value(c, 1.0), math.pi)
    assert s * h == pytest.approx(tm - math.sqrt(1e-5 / k), abs=1e-12)
    # ...and a turn just below the top is not a flip.
    c = parabola(math.pi - 1e-5)
    assert crossing(c, dense_value(c, 1.0), math.pi) == -1


def test_a_crossing_is_located_to_the_last_bits():
    # A step that ends over the top: the located s is the first double at or over the crossing
    # of the interpolant (regula falsi converges; the bracket ends one or two ulps wide).
    c = (3.0, 0.25, -0.02, 0.003, 0.0, 0.0, 0.0, 0.0)
    s = crossing(c, dense_value(c, 1.0), math.pi)
    assert abs(dense_value(c, s)) >= math.pi
    assert abs(dense_value(c, s - 4e-16)) < math.pi


def test_already_over_flips_at_zero_and_island_is_inf():
    t = kernels.flip_times(np.array([0.1, 0.0, 3.0]), np.array([math.pi, 0.2, 0.1]), SEED)
    assert t[0] == 0.0
    assert math.isinf(t[1])
    assert 0 < t[2] < 25


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(theta1=[0.1, 0.2], theta2=[0.1]), "theta1, theta2"),
        (dict(theta1=[np.nan], theta2=[0.1]), "theta1"),
        (dict(theta1=[0.1], theta2=[np.inf]), "theta2"),
        (dict(theta1=[[0.1]], theta2=[[0.1]]), "theta1"),
        (dict(t_max=0.0), "t_max"),
        (dict(t_max=-1.0), "t_max"),
        (dict(pendulum="third"), "pendulum"),
        (dict(flip_angle=-1.0), "flip_angle"),
        (dict(rtol=0.0), "rtol"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(kwargs, field):
    args = {"theta1": [0.5], "theta2": [2.0], **kwargs}
    with pytest.raises(ValueError, match=f"^{field}"):
        kernels.flip_times(args.pop("theta1"), args.pop("theta2"), **args)


@settings(max_examples=30, deadline=None)
@given(starts, st.sampled_from(["point", "rod"]), st.floats(0.2, 5.0), st.floats(0.2, 5.0))
def test_either_island_is_where_both_cannot_flip(points, model, mass2, length2):
    a, b = np.array(points).T
    physics = kernels.Pendulum(model=model, mass2=mass2, length2=length2)
    first = kernels.never_flips(a, b, physics, pendulum="first")
    second = kernels.never_flips(a, b, physics, pendulum="second")
    np.testing.assert_array_equal(
        kernels.never_flips(a, b, physics, pendulum="either"), first & second
    )


@pytest.mark.parametrize(
    ("physics", "kw"),
    [
        (SEED, dict(pendulum="second")),
        (SEED, dict(pendulum="either", flip_angle=TWO_PI)),
        (ROD, dict(pendulum="first")),
    ],
)
def test_continuing_equals_one_long_run(physics, kw):
    # A ladder of horizons, each rung going on from the last one's states, against one run to
    # the top rung: the same flip times and states to the last bit (no clipped last step).
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-math.pi, math.pi, (2, 600))
    a, b = np.concatenate([a, -a[:50]]), np.concatenate([b, -b[:50]])  # mirror pairs too
    times, states = kernels.flip_times(a, b, physics, t_max=2.0, with_states=True, **kw)
    for t_max in (3.5, 6.0, 9.0):
        going = np.isinf(times) & np.isfinite(states[:, 0])
        times[going], states[going] = kernels.continue_flips(
            a[going], b[going], states[going], physics, t_max=t_max, **kw
        )
    whole, whole_states = kernels.flip_times(a, b, physics, t_max=9.0, with_states=True, **kw)
    np.testing.assert_array_equal(times, whole)
    swinging = np.isinf(whole) & np.isfinite(whole_states[:, 0])
    assert 20 < swinging.sum() < a.size - 20  # the ladder had work on every rung's far side
    np.testing.assert_array_equal(states[swinging], whole_states[swinging])


def test_a_state_is_where_the_last_step_started_before_t_max():
    rng = np.random.default_rng(4)
    a, b = rng.uniform(-math.pi, math.pi, (2, 400))
    times, states = kernels.flip_times(a, b, SEED, t_max=3.0, with_states=True)
    integrated = np.isfinite(states[:, 0])
    assert not integrated[kernels.never_flips(a, b, SEED)].any()
    t, h = states[integrated, 0], states[integrated, 1]
    # Flipped: the flip lies in the step that starts there; still swinging: that step
    # reaches t_max, and it started before it.
    flipped = np.isfinite(times[integrated])
    assert np.all(t[flipped] <= times[integrated][flipped])
    assert np.all(times[integrated][flipped] <= t[flipped] + h[flipped])
    assert np.all((t[~flipped] < 3.0) & (t[~flipped] + h[~flipped] >= 3.0))
    energy = kernels.energy(*states[integrated][:, 2:6].T, SEED)
    at_rest = kernels.energy(a[integrated], b[integrated], 0.0, 0.0, SEED)
    np.testing.assert_allclose(energy, at_rest, atol=1e-6)


def test_continuing_refuses_states_it_cannot_use():
    with pytest.raises(ValueError, match="states"):
        kernels.continue_flips(np.zeros(2), np.zeros(2), np.zeros((2, 3)), t_max=5.0)
    with pytest.raises(ValueError, match="states"):
        kernels.continue_flips(np.zeros(1), np.zeros(1), np.full((1, 8), np.nan), t_max=5.0)
