"""The baseline's flip-time lanes with a cheaper sincos (issue 21, item 3's intermediate variant).

`lanes_with_sincos(terms, cache, source=...)` copies a kernels/ folder (by default a git
revision's, `revision_kernels`: kernel 2.2.0's theta lanes, which call sincos in every
right-hand side; this tree's lanes have none since 2.3.0) as a package of its own
(`kernels_sincos<terms>`, in a cache folder) whose trig.py evaluates sin and cos with `terms`
polynomial coefficients each beyond the first terms (kernels/trig.py, fdlibm's, has 6 and 6, about
1 ulp) and a two-term Cody-Waite reduction (its third term only matters beyond |x| ~ 2**20 *
1e-5). Everything else is that revision's own code, so the lanes differ from it in the sincos
alone. The coefficients below are near-minimax fits on |r| <= pi/4 (`fit` recomputes them); the
worst absolute errors of the doubles, evaluated in double arithmetic:

    terms  sin (degree)   cos (degree)
      6    8e-17 (13)     1.4e-16 (14)   (fdlibm's own: about 1 ulp)
      5    2.3e-15 (11)   2.1e-16 (12)
      4    2.3e-12 (9)    9.9e-14 (10)
      3    1.8e-9 (7)     9.5e-11 (8)

Both stay exactly odd and even, so mirror symmetry holds bit for bit.
"""

import importlib
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import kernels.trig as trig

ROOT = Path(__file__).resolve().parents[1]
KERNELS = ROOT / "kernels"
BASELINE = "8003618"  # kernel 2.2.0: the theta lanes the trig-free ones replaced


def revision_kernels(revision: str, cache: Path) -> Path:
    """kernels/ of a git revision of this repository, unpacked once under `cache` (git archive)."""
    target = cache / "revisions" / revision
    if not (target / "kernels" / "__init__.py").exists():
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision, "kernels"],
                                 capture_output=True, check=True).stdout  # fmt: skip
        target.mkdir(parents=True, exist_ok=True)
        subprocess.run(["tar", "-x", "-C", str(target)], input=archive, check=True)
    return target / "kernels"


def lanes_at(revision: str, cache: Path):
    """The kernels package of a git revision, imported as `kernels_<revision>`."""
    return _package(
        f"kernels_{revision}",
        {p.name: p.read_text() for p in revision_kernels(revision, cache).glob("*.py")},
        cache,
    )


# Coefficients of z = r^2 in (sin r - r) / r^3 and (cos r - 1 + z / 2) / z^2, from `fit`.
SIN = {
    6: (trig._S1, trig._S2, trig._S3, trig._S4, trig._S5, trig._S6),
    5: (-0.16666666666606084, 0.008333333321928222, -0.00019841262367977614,
        2.75550992875542e-06, -2.474548514913048e-08),
    4: (-0.16666666627997712, 0.008333328238604812, -0.0001983904374255597,
        2.716013795171951e-06),
    3: (-0.16666650668825442, 0.008331978641235681, -0.000194956338108348),
}  # fmt: skip
COS = {
    6: (trig._C1, trig._C2, trig._C3, trig._C4, trig._C5, trig._C6),
    5: (0.04166666666660226, -0.0013888888878274025, 2.4801580971554084e-05,
        -2.7555567112034383e-07, 2.0647736764528204e-09),
    4: (0.0416666666228266, -0.001388888375330752, 2.479951998583425e-05,
        -2.721023612134456e-07),
    3: (0.04166664686585754, -0.0013887367490141274, 2.4438448899795962e-05),
}  # fmt: skip

_TRIG = '''"""sin/cos with {terms} polynomial terms each (scripts/sincos_lanes.py), vectorizable."""

import numpy as np
from numba import njit

from .jit import FLAGS

_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11{pio2_3}
_ROUND = 6755399441055744.0


@njit(inline="always", **FLAGS)
def sincos(x):
    n = (x * _INV_PIO2 + _ROUND) - _ROUND
    r = {reduction}
    z = r * r
    s = r + r * z * {sin}
    c = 1.0 - 0.5 * z + z * z * {cos}
{quadrant}
    sv = c if odd else s
    cv = s if odd else c
{signs}
    return (-sv if neg_sin else sv), (-cv if neg_cos else cv)
'''
# The quadrant n mod 4 as kernels/trig.py takes it, from the integer n (a double-to-int64
# conversion, one instruction with AVX-512DQ, none in AVX2), or from the double n itself.
_INT_QUADRANT = (
    "    q = np.int64(n) & 3\n    odd = (q & 1) != 0",
    "    neg_sin = (q & 2) != 0\n    neg_cos = ((q + 1) & 2) != 0",
)
_FLOAT_QUADRANT = (
    "    m = n - 4.0 * np.floor(n * 0.25)  # n mod 4, exactly, in {0, 1, 2, 3}\n"
    "    odd = (m == 1.0) | (m == 3.0)",
    "    neg_sin = m >= 2.0\n    neg_cos = (m == 1.0) | (m == 2.0)",
)


def _horner(coefficients: tuple) -> str:
    text = repr(coefficients[-1])
    for c in reversed(coefficients[:-1]):
        text = f"({c!r} + z * {text})"
    return text


def lanes_with_sincos(terms: int, cache: Path, float_quadrant: bool = False,
                      source: Path | None = None):  # fmt: skip
    """The package `kernels_sincos<terms>[f]`: `source` (a kernels/ folder; by default this
    tree's) with trig.py replaced, imported.

    terms 6 is kernels/trig.py's own sincos (with its three-term reduction), so that with
    `float_quadrant` it gives the source's results bit for bit, by other instructions.
    """
    source = KERNELS if source is None else source
    name = f"kernels_sincos{terms}{'f' if float_quadrant else ''}"
    if source != KERNELS:
        name += f"_{source.parent.name}"
    reduction, pio2_3 = "(x - n * _PIO2_1) - n * _PIO2_2", ""
    if terms == 6:
        reduction = f"({reduction}) - n * _PIO2_3"
        pio2_3 = "\n_PIO2_3 = 2.02226624871116645580e-21"
    quadrant, signs = _FLOAT_QUADRANT if float_quadrant else _INT_QUADRANT
    trig = _TRIG.format(
        terms=terms, sin=_horner(SIN[terms]), cos=_horner(COS[terms]), reduction=reduction,
        pio2_3=pio2_3, quadrant=quadrant, signs=signs,
    )  # fmt: skip
    sources = {p.name: p.read_text() for p in source.glob("*.py")}
    sources["trig.py"] = trig
    return _package(name, sources, cache)


def _package(name: str, sources: dict[str, str], cache: Path):
    root = cache / "sincos-lanes"
    target = root / name
    stale = not target.exists() or any(
        not (target / f).exists() or (target / f).read_text() != text for f, text in sources.items()
    )
    if stale:  # rewrite only on a change, so numba's cache beside the copy stays valid
        shutil.rmtree(target, ignore_errors=True)
        target.mkdir(parents=True)
        for f, text in sources.items():
            (target / f).write_text(text)
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return importlib.import_module(name)


def fit(kind: str, terms: int, iterations: int = 60) -> tuple[tuple, float]:
    """Near-minimax coefficients on |r| <= pi/4 (Lawson's reweighted least squares, long double)
    and the worst absolute error of their doubles evaluated in doubles."""
    ld = np.longdouble
    quarter = ld("3.14159265358979323846264338327950288") / 4
    r = np.cos(np.linspace(0, np.pi / 2, 4000).astype(ld)) * quarter
    r = r[r > 1e-4]
    z = r * r
    if kind == "sin":
        g, w = (np.sin(r) - r) / r**3, r**3
    else:
        g, w = (np.cos(r) - 1 + z / 2) / (z * z), z * z
    v = np.stack([z**k for k in range(terms)], axis=1)
    weight = np.ones_like(r)
    for _ in range(iterations):
        a = v * (w * np.sqrt(weight))[:, None]
        rhs = g * w * np.sqrt(weight)
        scale = np.abs(a).max(axis=0)
        m = (a / scale).astype(np.float64)
        c = np.linalg.lstsq(m, rhs.astype(np.float64), rcond=None)[0].astype(ld) / scale
        for _ in range(2):  # refine the residual in long double
            res = (rhs - a @ c).astype(np.float64)
            c = c + np.linalg.lstsq(m, res, rcond=None)[0].astype(ld) / scale
        weight = weight * np.abs(w * (g - v @ c))
        weight = weight / weight.sum()
    c64 = c.astype(np.float64)
    x = np.linspace(-float(quarter), float(quarter), 200001)
    zz = x * x
    p = np.zeros_like(x)
    for k in reversed(range(terms)):
        p = p * zz + c64[k]
    if kind == "sin":
        val, ref = x + x * zz * p, np.sin(x.astype(ld))
    else:
        val, ref = 1.0 - 0.5 * zz + zz * zz * p, np.cos(x.astype(ld))
    return tuple(float(k) for k in c64), float(np.max(np.abs(val.astype(ld) - ref)))
