"""Explicit Runge-Kutta pairs for the double pendulum: checked tableaus, generated lane steps.

`check(name)` verifies a tableau of rk_tableaus.py in exact rational arithmetic: the weights sum
to 1 (and their doubles, summed exactly, to 1.0 to the last bit), every row of the stage matrix
sums to its node, and every order condition (one per rooted tree) holds up to the pair's orders.
`step_source(name)` writes one step of the pair on scalars, in the style of
kernels/integrators.py's dp5_step (straight-line, branch-free, FSAL accelerations in and out),
so that a lane loop over it vectorizes; `lane_core(name)` compiles the flip-time lane loop of
kernels/flip_core.py around it, counting accepted and rejected steps (a prototype: for the
work-precision comparison only, never imported by the kernels).
"""

import math
from fractions import Fraction
from functools import cache

from rk_tableaus import TABLEAUS, VERN7_DENSE

COEFFS = "ca, cb, cc, cp, cq"
ROOTS = {"dp5": 3}  # the controller's err**(-1/2**ROOTS * 2): sqrt chains vectorize, pow does not


def exact(name: str) -> dict:
    """The tableau with every coefficient as a Fraction of its published decimal string."""
    t = TABLEAUS[name]
    out = dict(t)
    for key in ("c", "b", "bhat", "e5", "bhat3"):
        if key in t:
            out[key] = {k: Fraction(v) for k, v in t[key].items()}
    out["a"] = {k: Fraction(v) for k, v in t["a"].items()}
    if "e5" in t:  # DOP853: the 5th-order weights are b - e5
        out["bhat"] = {i: out["b"].get(i, 0) - e for i, e in out["e5"].items()}
    return out


@cache
def trees(order: int) -> tuple:
    """Rooted trees with `order` nodes, each a sorted tuple of its subtrees."""
    if order == 1:
        return ((),)
    found = set()

    def forests(n, smallest):
        # multisets of trees with n nodes in all, subtrees in non-decreasing (order, tree) order
        if n == 0:
            yield ()
            return
        for k in range(1, n + 1):
            for sub in trees(k):
                if (k, sub) < smallest:
                    continue
                for rest in forests(n - k, (k, sub)):
                    yield ((k, sub), *rest)

    for forest in forests(order - 1, (0, ())):
        found.add(tuple(sorted(sub for _, sub in forest)))
    return tuple(sorted(found))


def _size(tree):
    return 1 + sum(_size(s) for s in tree)


def _gamma(tree):
    return _size(tree) * math.prod(_gamma(s) for s in tree)


def elementary_weights(a: dict, stages: int):
    """phi(tree) -> [Phi_i(tree) for stages i = 0..stages] (index 0 unused), cached: the
    elementary weights of the stage matrix a[(i, j)], in exact arithmetic."""
    cache = {}

    def phi(tree):
        if tree not in cache:
            vec = [Fraction(1)] * (stages + 1)
            for sub in tree:
                ps = phi(sub)
                vec = [
                    vec[i] * sum(a.get((i, j), 0) * ps[j] for j in range(1, i)) if i else 0
                    for i in range(stages + 1)
                ]
            cache[tree] = vec
        return cache[tree]

    return phi


def check(name: str) -> dict:
    """Residuals of the tableau's conditions (exact arithmetic); raises if one fails."""
    t = exact(name)
    s = t["stages"]
    a, c = t["a"], t["c"]
    tol = Fraction(1, 10**25)  # published to 30-40 digits
    row = max(abs(sum(a.get((i, j), 0) for j in range(1, i)) - c[i]) for i in range(2, s + 1))
    assert row < tol, (name, "row sums", float(row))
    for key in ("b", "bhat"):
        total = sum(t[key].values())
        assert abs(total - 1) < tol, (name, key, float(total - 1))
    # The doubles: within their own rounding of 1 (exactly 1.0 where the weights are small;
    # Verner's 6(5) has weights near +-176, whose doubles alone are 3e-14 apart).
    doubles = math.fsum(float(v) for v in t["b"].values())
    slack = math.fsum(math.ulp(float(v)) / 2 for v in t["b"].values())
    assert abs(doubles - 1.0) <= slack, (name, "b in doubles sums to", doubles)
    phi = elementary_weights(a, s)

    worst = {}
    pairs = [("b", t["order"]), ("bhat", t["embedded"])]
    if "bhat3" in t:  # DOP853's second estimator is of order 3
        pairs.append(("bhat3", 3))
    for key, order in pairs:
        w = t[key]
        res = Fraction(0)
        for p in range(1, order + 1):
            for tree in trees(p):
                ph = phi(tree)
                got = sum(w.get(i, 0) * ph[i] for i in range(1, s + 1))
                res = max(res, abs(got - Fraction(1, _gamma(tree))))
        assert res < tol, (name, key, "order conditions", float(res))
        worst[key] = float(res)
    # ...and the pair is not of a higher order than claimed (the next order's conditions fail).
    over = max(
        abs(sum(t["b"].get(i, 0) * phi(tr)[i] for i in range(1, s + 1)) - Fraction(1, _gamma(tr)))
        for tr in trees(t["order"] + 1)
    )
    assert over > tol, (name, "satisfies order", t["order"] + 1)
    orders = {f"{k}_order": v for k, v in worst.items()}
    return dict(row_sums=float(row), doubles_minus_1=doubles - 1.0, **orders)


def check_dense() -> dict:
    """Residuals of Verner's 7(6) interpolant's conditions (exact arithmetic), by order.

    With the extra stages appended to the tableau (stage 11 is the step's end: its row is the
    weights b), the weights b_i(s) must reproduce s^p / gamma(tree) for every rooted tree of
    order p, at every s; checked at s = 1/3, 1/2, 7/10 and 1 (where b_i(1) = b_i). Returns the
    worst residual per order, 1 to 8.
    """
    t = exact("vern7")
    a = dict(t["a"])
    a.update({k: Fraction(v) for k, v in VERN7_DENSE["a"].items()})
    a.update({(11, j): w for j, w in t["b"].items()})
    r = {k: Fraction(v) for k, v in VERN7_DENSE["r"].items()}
    stages = VERN7_DENSE["stages"]
    phi = elementary_weights(a, stages)

    worst = dict.fromkeys(range(1, 9), 0.0)
    for s in (Fraction(1, 3), Fraction(1, 2), Fraction(7, 10), Fraction(1)):
        w = {i: sum(r.get((i, k), 0) * s**k for k in range(1, 8)) for i in range(1, stages + 1)}
        for p in worst:
            for tree in trees(p):
                got = sum(w[i] * phi(tree)[i] for i in range(1, stages + 1))
                worst[p] = max(worst[p], float(abs(got - s**p / _gamma(tree))))
    ends = max(abs(sum(r.get((i, k), 0) for k in range(1, 8)) - t["b"].get(i, 0))
               for i in range(1, stages + 1))  # fmt: skip
    return dict(orders=worst, end_minus_b=float(ends))


def _terms(weights, first, stage):
    parts = [f"{float(w)!r} * {first if j == 1 else stage(j)}" for j, w in weights if w != 0]
    return " + ".join(parts)


def step_source(name: str, fn: str = "step") -> str:
    """Python source of one step of `name` on scalars, returning the state, FSAL accels, err2."""
    t = exact(name)
    s, a = t["stages"], t["a"]
    lines = [f"def {fn}(p1, p2, q1, q2, f1, f2, h, rtol, atol, ca, cb, cc, cp, cq):"]
    last = s - 1 if t["fsal"] else s
    for i in range(2, last + 1):
        row = [(j, a.get((i, j), 0)) for j in range(1, i)]
        for k in (1, 2):
            x = _terms(row, f"q{k}", lambda j, k=k: f"v{k}_{j}")
            v = _terms(row, f"f{k}", lambda j, k=k: f"g{k}_{j}")
            lines.append(f"    x{k} = p{k} + h * ({x})")
            lines.append(f"    v{k}_{i} = q{k} + h * ({v})")
        lines.append(f"    g1_{i}, g2_{i} = accelerations(x1, x2, v1_{i}, v2_{i}, {COEFFS})")
    b = [(j, t["b"].get(j, 0)) for j in range(1, s + 1)]
    for k in (1, 2):
        lines.append(f"    n{k} = p{k} + h * ({_terms(b, f'q{k}', lambda j, k=k: f'v{k}_{j}')})")
        lines.append(f"    m{k} = q{k} + h * ({_terms(b, f'f{k}', lambda j, k=k: f'g{k}_{j}')})")
    lines.append("    e1, e2 = accelerations(n1, n2, m1, m2, ca, cb, cc, cp, cq)")
    if t["fsal"]:
        lines.append(f"    v1_{s}, v2_{s}, g1_{s}, g2_{s} = m1, m2, e1, e2")
    sizes = "    s_p1, s_p2, s_q1, s_q2 = " + ", ".join(
        f"atol + rtol * _big({u}, {w})"
        for u, w in (("p1", "n1"), ("p2", "n2"), ("q1", "m1"), ("q2", "m2"))
    )
    lines.append(sizes)

    def norm(weights, out):
        w = [(j, weights.get(j, 0)) for j in range(1, s + 1)]
        lines.append(f"    {out} = 0.0")
        for k in (1, 2):
            for var, first, st in (("p", f"q{k}", "v"), ("q", f"f{k}", "g")):
                expr = _terms(w, first, lambda j, st=st, k=k: f"{st}{k}_{j}")
                lines.append(f"    r = h * ({expr}) / s_{var}{k}")
                lines.append(f"    {out} += r * r")

    if "e5" in t:  # DOP853: scipy's blend of the 5th- and 3rd-order estimates
        norm(t["e5"], "e5")
        norm({j: t["b"].get(j, 0) - t["bhat3"].get(j, 0) for j in range(1, s + 1)}, "e3")
        lines.append("    den = 4.0 * (e5 + 0.01 * e3)")
        lines.append("    err2 = e5 * e5 / den if den > 0.0 else 0.0")
    else:
        norm({j: t["b"].get(j, 0) - t["bhat"].get(j, 0) for j in range(1, s + 1)}, "err2")
        lines.append("    err2 = 0.25 * err2")
    lines.append("    return n1, n2, m1, m2, e1, e2, err2")
    return "\n".join(lines) + "\n"


def evaluations_per_step(name: str) -> int:
    """Right-hand-side evaluations per step attempt (the end's accelerations included)."""
    t = TABLEAUS[name]
    return t["stages"] - 1 if t["fsal"] else t["stages"]


_CORE = """
def core(theta1, theta2, out, counts, coeffs, t_max, watch1, watch2, angle, rtol, atol, h0, h_max):
    ca, cb, cc, cp, cq = coeffs
    n = theta1.shape[0]
    lane = np.zeros(19 * L)
    nostart = np.empty((0, 8))
    point = np.full(L, -1, dtype=np.int64)
    taken = 0
    active = 0
    for j in range(L):
        if taken < n:
            load(lane, point, j, taken, theta1, theta2, nostart, h0, coeffs)
            lane[17 * L + j] = 1.0
            taken += 1
            active += 1
    while active > 0:
        for j in range(L):
            a1 = lane[j]
            a2 = lane[L + j]
            w1 = lane[2 * L + j]
            w2 = lane[3 * L + j]
            tj = lane[6 * L + j]
            remaining = t_max - tj
            last = lane[7 * L + j] >= remaining
            hs = remaining if last else lane[7 * L + j]
            n1, n2, m1, m2, g1, g2, err2 = step(
                a1, a2, w1, w2, lane[4 * L + j], lane[5 * L + j], hs, rtol, atol, ca, cb, cc, cp, cq
            )
            ok = err2 <= 1.0
            fac, root = factor(err2, lane[17 * L + j])
            fac = fac if ok or fac < 1.0 else 1.0
            lane[17 * L + j] = root if ok else lane[17 * L + j]
            hn = hs * fac
            lane[7 * L + j] = h_max if hn > h_max else hn
            lane[8 * L + j] = a1
            lane[9 * L + j] = a2
            lane[10 * L + j] = w1
            lane[11 * L + j] = w2
            lane[12 * L + j] = tj
            lane[13 * L + j] = hs
            lane[14 * L + j] = lane[4 * L + j]
            lane[15 * L + j] = lane[5 * L + j]
            near = (watch1 & near_top(a1, n1, w1, m1, hs, angle)) | (
                watch2 & near_top(a2, n2, w2, m2, hs, angle)
            )
            lane[16 * L + j] = (ok & near) + 2.0 * (ok & last) + 4.0 * ok
            lane[j] = n1 if ok else a1
            lane[L + j] = n2 if ok else a2
            lane[2 * L + j] = m1 if ok else w1
            lane[3 * L + j] = m2 if ok else w2
            lane[4 * L + j] = g1 if ok else lane[4 * L + j]
            lane[5 * L + j] = g2 if ok else lane[5 * L + j]
            lane[6 * L + j] = (t_max if last else tj + hs) if ok else tj
        for j in range(L):
            i = point[j]
            if i < 0:
                continue
            flags = int(lane[16 * L + j])
            if flags & 4:
                counts[0] += 1
            else:
                counts[1] += 1
            done = False
            if flags & 1:
                frac = 2.0
                h = lane[13 * L + j]
                if watch1:
                    s1 = crossing(lane[8 * L + j], lane[j], lane[10 * L + j], lane[2 * L + j],
                                  lane[14 * L + j], lane[4 * L + j], h, angle)
                    if s1 >= 0.0:
                        frac = s1
                if watch2:
                    s2 = crossing(lane[9 * L + j], lane[L + j], lane[11 * L + j],
                                  lane[3 * L + j], lane[15 * L + j], lane[5 * L + j], h, angle)
                    if 0.0 <= s2 < frac:
                        frac = s2
                if frac <= 1.0:
                    out[i] = lane[12 * L + j] + frac * h
                    done = True
            if not done and flags & 2:
                out[i] = np.inf
                done = True
            if done:
                if taken < n:
                    load(lane, point, j, taken, theta1, theta2, nostart, h0, coeffs)
                    lane[17 * L + j] = 1.0
                    taken += 1
                else:
                    point[j] = -1
                    for f in range(0, 8 * L, L):
                        lane[f + j] = 0.0
                    active -= 1
"""


@cache
def lane_core(name: str, pi: bool = False, fac_max: float = 5.0, safety: float = 0.9):
    """The jitted lane loop around `name`'s step: core(theta1, theta2, out, counts, ...).

    The controller: fac = safety * err**(-1/2**(ROOTS - 1)), or with `pi` (orders 7-8)
    safety * err**(-3/32) * err_previous**(1/16) (Gustafsson's PI, alpha 0.7/k and beta 0.4/k for
    k = 8, rounded to sums of powers of 1/2: sqrt chains vectorize, pow does not).
    """
    import dp5_lanes
    import numpy as np
    from numba import njit

    import kernels.flip_core as fc
    from kernels.dynamics import accelerations

    flags = dict(fastmath={"contract"}, error_model="numpy")
    roots = ROOTS.get(name, 4)
    # Every prototype locates flips on kernel 2.0.0's quintic Hermite (no extra stages), as the
    # work-precision comparison did.
    ns = dict(np=np, accelerations=accelerations, crossing=dp5_lanes.crossing, near_top=fc._near)
    ns["_big"] = njit(inline="always", **flags)(lambda u, w: abs(u) if abs(u) > abs(w) else abs(w))
    chain = "err2"
    for _ in range(roots):
        chain = f"math.sqrt({chain})"
    if pi:
        fsrc = (
            "def factor(err2, old):\n"
            "    r8 = math.sqrt(math.sqrt(math.sqrt(math.sqrt(err2))))\n"
            "    r8 = r8 if r8 > 1e-6 else 1e-6\n"
            "    r16 = math.sqrt(r8)\n"
            "    r32 = math.sqrt(r16)\n"
            f"    fac = {safety} * r32 * old / r8\n"
            f"    fac = {fac_max} if fac > {fac_max} else fac\n"
            "    fac = fac if fac > 0.2 else 0.2\n"
            "    return fac, (r16 if r16 > 1e-3 else 1e-3)\n"
        )
    else:
        fsrc = (
            "def factor(err2, old):\n"
            f"    fac = {safety} / {chain}\n"
            f"    fac = {fac_max} if fac > {fac_max} else fac\n"
            "    return (fac if fac > 0.2 else 0.2), old\n"
        )
    ns["math"] = math
    exec(fsrc, ns)
    ns["factor"] = njit(inline="always", **flags)(ns["factor"])
    exec(step_source(name), ns)
    ns["step"] = njit(inline="always", **flags)(ns["step"])
    ns["load"] = njit(**flags)(dp5_lanes._load.py_func)
    ns["L"] = fc.LANES
    exec(_CORE, ns)
    return njit(nogil=True, **flags)(ns["core"])
