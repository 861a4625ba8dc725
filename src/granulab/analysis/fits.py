"""Distribution fits and number distributions of recorded particle quantities.

* Weibull distribution of spray-zone residence times, 004 eq (18) and table 4;
* Gumbel (max or min) distributions of particle velocities, seed 000 slide "stable
  spouted bed behaviour" ("the shape of velocity distribution changes from Gumbel Max
  to Gumbel Min (skewed to the left)");
* number density ``q_0`` and cumulative number distribution ``Q_0`` (004 Figs 9, 10, 12).

Both fits are maximum likelihood, written out as the one-parameter profile equations
(solved with a bracketing root finder), so they are deterministic and need no start
values.  Results are :class:`typing.NamedTuple` of plain Python numbers (``fit._asdict()``
is a JSON-serialisable dict).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .validation import AnalysisInputError, as_edges, as_samples

__all__ = [
    "GumbelFit",
    "WeibullFit",
    "cumulative",
    "gumbel_cdf",
    "gumbel_fit",
    "gumbel_pdf",
    "number_density",
    "weibull_cdf",
    "weibull_fit",
    "weibull_mean",
    "weibull_pdf",
]


class WeibullFit(NamedTuple):
    """Maximum-likelihood Weibull fit of 004 eq (18).

    ``a`` scale [unit of the samples, s for residence times], ``b`` shape [-], ``n``
    number of samples, ``ks_statistic`` the Kolmogorov-Smirnov distance between the
    samples and the fitted CDF [-].
    """

    a: float
    b: float
    n: int
    ks_statistic: float


class GumbelFit(NamedTuple):
    """Maximum-likelihood Gumbel fit (seed 000): location ``mu`` and scale ``beta`` [unit
    of the samples, m/s for velocities], ``kind`` ``"max"`` (right-skewed) or ``"min"``
    (left-skewed), ``n`` samples, Kolmogorov-Smirnov distance ``ks_statistic`` [-]."""

    mu: float
    beta: float
    kind: str
    n: int
    ks_statistic: float


# --------------------------------------------------------------------------- Weibull

def weibull_pdf(t, a: float, b: float):
    """Weibull number density ``q_0(t) = b a^-b t^(b-1) exp(-(t/a)^b)``, 004 eq (18) [1/s].

    ``a`` is the **scale** [s] and ``b`` the **shape** [-]: ``(t/a)^b`` is dimensionless
    only with ``a`` in seconds, and the printed factor ``b a^-b`` is the usual
    ``(b/a)(t/a)^(b-1)`` with ``t^(b-1)`` pulled out.  ``t >= 0`` [s], any shape; 0 for t < 0.

    Consistency with 004 table 4: ``a = 0.09 s, b = 2.05`` has mean
    ``a Gamma(1 + 1/b) = 0.0797 s``, median ``a ln2^(1/b) = 0.0753 s`` and mode
    ``a ((b-1)/b)^(1/b) = 0.0649 s``, against the tabulated mean residence time 0.0524 s
    (and 0.0682 s against 0.0404 s for ``a = 0.077, b = 2.09``).  Reading ``a`` as the
    shape instead gives a scale of 2 s, and reading eq (18) as ``exp(-t^b / a)`` gives a
    mean of 0.27 s, so the scale/shape reading above is the only sensible one; the
    table's (a, b) simply do not reproduce its own means (about 1.5x too long), probably
    fitted to a differently binned or truncated histogram.  Compare means, not (a, b).
    """
    t = np.asarray(t, dtype=np.float64)
    tt = np.maximum(t, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = b * a ** -b * tt ** (b - 1.0) * np.exp(-(tt / a) ** b)
    return np.where(t < 0.0, 0.0, q)


def weibull_cdf(t, a: float, b: float):
    """Weibull cumulative distribution ``Q_0(t) = 1 - exp(-(t/a)^b)`` (integral of
    004 eq (18)); ``a`` scale [s], ``b`` shape [-]; 0 for ``t < 0``."""
    t = np.asarray(t, dtype=np.float64)
    return np.where(t < 0.0, 0.0, -np.expm1(-(np.maximum(t, 0.0) / a) ** b))


def weibull_mean(a: float, b: float) -> float:
    """Mean of 004 eq (18): ``a Gamma(1 + 1/b)`` [s]."""
    return float(a * math.gamma(1.0 + 1.0 / b))


def _weibull_shape_equation(b: float, x: np.ndarray, log_x: np.ndarray) -> float:
    """Profile-likelihood equation of the shape, increasing in ``b``:
    ``sum(x^b ln x) / sum(x^b) - 1/b - mean(ln x) = 0`` (x scaled to max 1, no overflow)."""
    w = np.exp(b * log_x)
    return float(np.dot(w, log_x) / w.sum() - 1.0 / b - log_x.mean())


def weibull_fit(samples) -> WeibullFit:
    """Maximum-likelihood fit of 004 eq (18) (location fixed at 0) to positive samples.

    ``samples`` (n,) [s], n >= 2, > 0, not all equal.  The shape ``b`` solves the profile
    equation ``sum(t^b ln t)/sum(t^b) - 1/b - mean(ln t) = 0`` (unique root, the left side
    increases in b); then ``a = (mean(t^b))^(1/b)``.  Same estimator as
    ``scipy.stats.weibull_min.fit(samples, floc=0)``.
    """
    x = as_samples(samples, "samples", min_count=2, positive=True)
    x_max = float(x.max())
    log_x = np.log(x / x_max)
    if np.ptp(log_x) <= 1e-12:
        raise AnalysisInputError("weibull_fit: all samples are equal (to 1e-12); the shape is unbounded")
    lo, hi = 1e-3, 1.0
    while _weibull_shape_equation(hi, x, log_x) < 0.0:
        lo, hi = hi, 4.0 * hi
        if hi > 1e6:
            raise AnalysisInputError("weibull_fit: no shape parameter below 1e6 fits the samples")
    from scipy import optimize, stats  # here, not at import: ~0.3 s CPU of every start

    b = optimize.brentq(_weibull_shape_equation, lo, hi, args=(x, log_x), xtol=1e-14, rtol=1e-13)
    a = x_max * float(np.mean(np.exp(b * log_x))) ** (1.0 / b)
    ks = stats.kstest(x, lambda t: weibull_cdf(t, a, b)).statistic
    return WeibullFit(a=float(a), b=float(b), n=int(x.size), ks_statistic=float(ks))


# --------------------------------------------------------------------------- Gumbel

def _check_kind(kind: str) -> float:
    if kind == "max":
        return 1.0
    if kind == "min":
        return -1.0
    raise AnalysisInputError(f"Gumbel kind must be 'max' or 'min', got {kind!r}")


def gumbel_pdf(x, mu: float, beta: float, kind: str = "max"):
    """Gumbel density [1/unit of x] (seed 000 velocity distributions).

    ``kind="max"`` (right-skewed, long tail to high values):
    ``f = exp(-(z + exp(-z))) / beta`` with ``z = (x - mu)/beta``;
    ``kind="min"`` (left-skewed): ``f = exp(z - exp(z)) / beta``.
    ``mu`` location (the mode), ``beta > 0`` scale; mean ``mu +- 0.5772 beta``.
    """
    s = _check_kind(kind)
    z = s * (np.asarray(x, dtype=np.float64) - mu) / beta
    with np.errstate(over="ignore"):          # far tail: exp(-z) = inf -> density 0
        return np.exp(-(z + np.exp(-z))) / beta


def gumbel_cdf(x, mu: float, beta: float, kind: str = "max"):
    """Gumbel CDF: max ``exp(-exp(-z))``, min ``1 - exp(-exp(z))``, ``z = (x - mu)/beta``."""
    s = _check_kind(kind)
    z = (np.asarray(x, dtype=np.float64) - mu) / beta
    with np.errstate(over="ignore"):
        if s > 0.0:
            return np.exp(-np.exp(-z))
        return -np.expm1(-np.exp(z))


def _gumbel_max_scale_equation(beta: float, y: np.ndarray) -> float:
    """Profile equation of the max-Gumbel scale, ``y`` centred:
    ``beta - mean(y) + sum(y e^(-y/beta)) / sum(e^(-y/beta)) = 0``."""
    e = -y / beta
    w = np.exp(e - e.max())
    return float(beta - y.mean() + np.dot(w, y) / w.sum())


def gumbel_fit(samples, kind: str = "max") -> GumbelFit:
    """Maximum-likelihood Gumbel fit (seed 000: particle velocity distributions).

    ``samples`` (n,) [any unit, m/s for velocities], n >= 2, not all equal; ``kind``
    ``"max"`` or ``"min"`` (a min-Gumbel fit of x is the max-Gumbel fit of -x).  For the
    max form the scale solves ``beta = mean(x) - sum(x e^(-x/beta)) / sum(e^(-x/beta))``
    and ``mu = -beta ln(mean(e^(-x/beta)))``; same estimator as ``scipy.stats.gumbel_r.fit``.
    """
    s = _check_kind(kind)
    x = as_samples(samples, "samples", min_count=2)
    y0 = s * x
    shift = float(y0.mean())
    y = y0 - shift                      # centred: the equation is translation invariant
    spread = float(y.std())
    if spread == 0.0:
        raise AnalysisInputError("gumbel_fit: all samples are equal; the scale is 0")
    lo, hi = 1e-6 * spread, 10.0 * spread
    from scipy import optimize, stats

    beta = optimize.brentq(_gumbel_max_scale_equation, lo, hi, args=(y,), xtol=1e-15 * spread, rtol=1e-13)
    e = -y / beta
    mu_y = -beta * (math.log(float(np.mean(np.exp(e - e.max())))) + float(e.max()))
    mu = s * (mu_y + shift)
    ks = stats.kstest(x, lambda v: gumbel_cdf(v, mu, beta, kind)).statistic
    return GumbelFit(mu=float(mu), beta=float(beta), kind=kind, n=int(x.size), ks_statistic=float(ks))


# --------------------------------------------------------------------------- q0, Q0

def number_density(samples, bins=50) -> tuple[np.ndarray, np.ndarray]:
    """Number density distribution ``q_0`` of 004 Figs 9-10 (residence times, crossing lengths).

    ``samples`` (n,) [unit u]; ``bins`` an int (equal bins over the sample range) or edges
    (m + 1,) [u].  Returns bin centres (m,) [u] and ``q0`` (m,) [1/u] with
    ``sum(q0 * width) = 1`` over the samples inside the edges (samples outside given
    edges are not counted).  Empty input or no sample inside: ``q0`` all zeros.
    """
    x = np.asarray(samples, dtype=np.float64).ravel()
    if np.isscalar(bins) or np.ndim(bins) == 0:
        n_bins = int(bins)
        if n_bins < 1:
            raise AnalysisInputError(f"bins must be >= 1, got {n_bins}")
        if x.size:
            lo, hi = float(x.min()), float(x.max())
        else:
            lo, hi = 0.0, 1.0
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
        edges = np.linspace(lo, hi, n_bins + 1)
    else:
        edges = as_edges(bins, "bins")
    counts, _ = np.histogram(x, bins=edges)
    width = np.diff(edges)
    total = counts.sum()
    q0 = counts / (total * width) if total else np.zeros_like(width)
    return 0.5 * (edges[1:] + edges[:-1]), q0


def cumulative(samples) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative number distribution ``Q_0`` (004 Fig 12): sorted samples (n,) and
    ``Q0 = (1..n)/n`` (n,) [-], the empirical CDF evaluated at each sample."""
    x = np.sort(np.asarray(samples, dtype=np.float64).ravel())
    return x, np.arange(1, x.size + 1, dtype=np.float64) / max(x.size, 1)
