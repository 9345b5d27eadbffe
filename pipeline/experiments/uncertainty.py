"""The uncertainty exponent of a basin boundary: the fraction f(eps) of eps-uncertain starts.

A start x is eps-uncertain when x and x + eps e (e a random unit vector) have different
outcomes (Grebogi, McDonald, Ott and Yorke, Phys. Lett. A 99, 415, 1983). For a boundary of box
dimension D in the plane f ~ eps^alpha with alpha = 2 - D; a fat fractal (Farmer 1985) keeps a
positive fraction f0 of uncertain starts however small eps: f = f0 + A eps^beta. The starts
are drawn here, the outcomes computed elsewhere (the pipeline's cluster, or a synthetic map in
tests/test_uncertainty.py), and both laws fitted here with bootstrap errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure

__all__ = ["UncertaintyFit", "fit_uncertainty", "plot_uncertainty", "uncertainty_starts"]

Floats = npt.NDArray[np.float64]


def uncertainty_starts(
    window: tuple[tuple[float, float], tuple[float, float]],
    epsilons: Floats,
    n: int,
    seed: int,
) -> tuple[Floats, Floats, Floats, Floats]:
    """n random starts in the window, each with its moved copies for every eps (rad).

    Returns (theta1, theta2) of shape (n,) and moved (theta1, theta2) of shape (n, len(eps)):
    one random direction per start, shared by its eps. The starts keep max(eps) from the
    window's edges, so no moved start leaves it.
    """
    (lo1, hi1), (lo2, hi2) = window
    margin = float(np.max(epsilons))
    if hi1 - lo1 <= 2 * margin or hi2 - lo2 <= 2 * margin:
        raise ValueError(f"the window is too small for eps up to {margin} rad")
    rng = np.random.default_rng(seed)
    theta1 = rng.uniform(lo1 + margin, hi1 - margin, n)
    theta2 = rng.uniform(lo2 + margin, hi2 - margin, n)
    angle = rng.uniform(0.0, 2 * math.pi, n)
    eps = np.asarray(epsilons, dtype=np.float64)[None, :]
    moved1 = theta1[:, None] + eps * np.cos(angle)[:, None]
    moved2 = theta2[:, None] + eps * np.sin(angle)[:, None]
    return theta1, theta2, moved1, moved2


@dataclass(frozen=True)
class UncertaintyFit:
    """Both fits of f(eps), with standard errors from a bootstrap over the starts.

    Power law f = c eps^alpha, D = 2 - alpha; fat fractal f = f0 + A eps^beta (f0 >= 0).
    """

    epsilons: tuple[float, ...]
    fractions: tuple[float, ...]
    samples: int
    alpha: float
    alpha_error: float
    prefactor: float
    f0: float
    f0_error: float
    amplitude: float
    beta: float
    beta_error: float

    @property
    def dimension(self) -> float:
        """D = 2 - alpha of the power law."""
        return 2.0 - self.alpha

    @property
    def f0_bound(self) -> float:
        """A one-sided 95 % upper bound on f0 that needs no fit: f0 <= f(eps) for every eps
        (A >= 0), so f at the smallest eps plus 1.645 binomial standard errors.
        """
        k = int(np.argmin(self.epsilons))
        f = self.fractions[k]
        return f + 1.645 * math.sqrt(max(f * (1 - f), 1 / self.samples) / self.samples)

    @property
    def local_alpha(self) -> tuple[float, ...]:
        """The slope of log f against log eps between every eps and the one two steps on."""
        eps, f = np.log(self.epsilons), np.log(np.maximum(self.fractions, 1e-300))
        return tuple(float((f[k + 2] - f[k]) / (eps[k + 2] - eps[k])) for k in range(len(eps) - 2))

    @property
    def f0_significance(self) -> float:
        """f0 in units of its standard error (inf when the error is 0 and f0 > 0)."""
        if self.f0_error > 0:
            return self.f0 / self.f0_error
        return math.inf if self.f0 > 0 else 0.0


def _power_law(eps: Floats, k: Floats, n: int) -> tuple[float, float]:
    use = k > 0
    if use.sum() < 2:
        return math.nan, math.nan
    f = k[use] / n
    weight = n * f / np.maximum(1 - f, 1e-12)  # 1 / var(log f) for a binomial count
    slope, intercept = np.polyfit(np.log(eps[use]), np.log(f), 1, w=np.sqrt(weight))
    return float(slope), float(math.exp(intercept))


_BETAS = np.geomspace(0.01, 3.0, 240)


def _fat_fractal(eps: Floats, k: Floats, n: int) -> tuple[float, float, float]:
    # Weighted least squares in (f0, A) for every beta of a grid at once (the model is linear
    # in them), f0 >= 0 enforced, and the beta of least chi^2: a profile fit with no start value.
    f = k / n
    smooth = (k + 0.5) / (n + 1.0)
    weight = n / (smooth * (1 - smooth))
    x = eps[None, :] ** _BETAS[:, None]
    s0, sf = weight.sum(), (weight * f).sum()
    sx, sxx, sxf = (x * weight).sum(1), (x * x * weight).sum(1), (x * f * weight).sum(1)
    det = s0 * sxx - sx * sx
    f0 = (sxx * sf - sx * sxf) / det
    amp = (s0 * sxf - sx * sf) / det
    on_edge = f0 < 0  # the constrained optimum lies on f0 = 0
    f0 = np.where(on_edge, 0.0, f0)
    amp = np.where(on_edge, sxf / sxx, amp)
    chi2 = (((f0[:, None] + amp[:, None] * x - f[None, :]) ** 2) * weight[None, :]).sum(1)
    best = int(np.argmin(chi2))
    return float(f0[best]), float(amp[best]), float(_BETAS[best])


def fit_uncertainty(
    epsilons: Floats, uncertain: npt.NDArray[np.bool_], bootstrap: int = 200, seed: int = 0
) -> UncertaintyFit:
    """Fit f(eps) from a (starts, eps) table of which start is eps-uncertain."""
    eps = np.asarray(epsilons, dtype=np.float64)
    table = np.asarray(uncertain, dtype=bool)
    n = table.shape[0]
    if table.ndim != 2 or table.shape[1] != eps.size or n == 0:
        raise ValueError(f"uncertain: expected (starts, {eps.size}), got {table.shape}")
    counts = table.sum(axis=0).astype(np.float64)
    alpha, prefactor = _power_law(eps, counts, n)
    f0, amplitude, beta = _fat_fractal(eps, counts, n)
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(bootstrap):
        resampled = table[rng.integers(0, n, n)].sum(axis=0).astype(np.float64)
        draws.append((_power_law(eps, resampled, n)[0], *_fat_fractal(eps, resampled, n)))
    spread = np.nanstd(np.array(draws), axis=0) if draws else np.full(4, math.nan)
    return UncertaintyFit(
        epsilons=tuple(float(e) for e in eps),
        fractions=tuple(float(c / n) for c in counts),
        samples=n,
        alpha=alpha,
        alpha_error=float(spread[0]),
        prefactor=prefactor,
        f0=f0,
        f0_error=float(spread[1]),
        amplitude=amplitude,
        beta=beta,
        beta_error=float(spread[3]),
    )


def plot_uncertainty(fit: UncertaintyFit, path: str | Path, title: str) -> Path:
    """A log-log plot of f(eps) with binomial error bars and both fitted laws."""
    eps, f, n = np.array(fit.epsilons), np.array(fit.fractions), fit.samples
    figure = Figure(figsize=(6.4, 4.4), dpi=110)
    axes = figure.subplots()
    error = np.sqrt(np.maximum(f * (1 - f), 1 / n) / n)
    shown = f > 0
    axes.errorbar(eps[shown], f[shown], yerr=error[shown], fmt="o", ms=4, label="measured")
    fine = np.geomspace(eps.min(), eps.max(), 200)
    axes.plot(
        fine,
        fit.prefactor * fine**fit.alpha,
        label=f"power law: α = {fit.alpha:.3f} ± {fit.alpha_error:.3f}, D = {fit.dimension:.3f}",
    )
    axes.plot(
        fine,
        fit.f0 + fit.amplitude * fine**fit.beta,
        "--",
        label=f"f₀ + A ε^β: f₀ = {fit.f0:.2g} ± {fit.f0_error:.1g}, β = {fit.beta:.2f}",
    )
    axes.set(xscale="log", yscale="log", xlabel="ε (rad)", ylabel="fraction uncertain f(ε)")
    axes.set_title(title, fontsize=9)
    axes.legend(fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    return path
