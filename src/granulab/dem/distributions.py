"""Particle size distributions (number basis, diameters in metres).

A size distribution is a model slot (DESIGN.md §1, principle 3): the config keyword
``kind`` is the registry name, the other keys are the constructor parameters::

    make_distribution({"kind": "lognormal", "median": 1.0e-3, "sigma_geometric": 1.2,
                       "d_min": 0.6e-3, "d_max": 1.6e-3})

Registered kinds: ``mono``, ``normal`` (truncated), ``lognormal`` (optionally truncated)
and ``table`` (piecewise-linear cumulative curve, number or mass basis).

Conventions
-----------
* Every distribution is a *number* distribution of the particle diameter ``d`` [m]:
  ``sample(n, rng)`` returns ``n`` independent diameters, shape ``(n,)``.
* ``moment(k)`` is the raw number moment ``E[d^k]`` [m^k] in closed form;
  ``mean() = E[d]``, ``std() = sqrt(E[d^2] - E[d]^2)`` and the Sauter diameter
  ``d32() = E[d^3] / E[d^2]`` follow from it.
* Truncation bounds ``d_min``/``d_max`` cut the parent distribution and renormalise it;
  the shape parameters (``mean``/``std`` of ``normal``, ``median``/``mean``/
  ``sigma_geometric`` of ``lognormal``) always refer to the *parent* (untruncated)
  distribution.  ``mean()`` etc. return the moments of the truncated distribution
  actually sampled.
* A table given on mass basis (cumulative mass fraction ``Q3(d)``, e.g. sieve data) is
  converted to number basis with ``q0(d) ∝ q3(d) / d^3`` (mass of one particle
  ∝ d^3), exactly for the piecewise-constant density ``q3`` implied by the
  piecewise-linear ``Q3``.
"""
from __future__ import annotations

import inspect
import math
from abc import ABC, abstractmethod
from typing import Any, Callable, ClassVar

import numpy as np
from scipy import special

__all__ = [
    "DISTRIBUTIONS", "DistributionError", "LogNormal", "Mono", "SizeDistribution", "Table",
    "TruncatedNormal", "as_generator", "make_distribution", "register_distribution",
]


class DistributionError(ValueError):
    """Invalid size-distribution parameters or specification."""


def as_generator(rng: Any) -> np.random.Generator:
    """Return a ``numpy.random.Generator`` from a Generator, an int seed or ``None``."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, (int, np.integer)):
        return np.random.default_rng(rng)
    raise DistributionError(
        f"rng must be a numpy.random.Generator, an int seed or None; got {type(rng).__name__}")


DISTRIBUTIONS: dict[str, type["SizeDistribution"]] = {}


def register_distribution(name: str) -> Callable[[type], type]:
    """Class decorator: register a :class:`SizeDistribution` under ``name``."""
    def deco(cls: type) -> type:
        cls.kind = name
        DISTRIBUTIONS[name] = cls
        return cls
    return deco


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise DistributionError(f"{name} must be a finite diameter > 0 m; got {value!r}")
    return value


def _check_bounds(d_min: float, d_max: float) -> tuple[float, float]:
    d_min, d_max = float(d_min), float(d_max)
    if not (math.isfinite(d_min) and d_min >= 0.0):
        raise DistributionError(f"d_min must be finite and >= 0 m; got {d_min!r}")
    if math.isnan(d_max) or d_max <= 0.0:
        raise DistributionError(f"d_max must be > 0 m (inf allowed); got {d_max!r}")
    if d_min >= d_max:
        raise DistributionError(f"d_min must be < d_max; got d_min={d_min!r} m >= d_max={d_max!r} m")
    return d_min, d_max


def _check_count(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise DistributionError(f"sample count n must be an integer >= 0; got {n!r}")
    return int(n)


class SizeDistribution(ABC):
    """A number distribution of particle diameters [m] (see module docstring)."""

    kind: ClassVar[str] = ""

    @abstractmethod
    def sample(self, n: int, rng: Any = None) -> np.ndarray:
        """``n`` independent diameters [m], shape ``(n,)``, float64."""

    @abstractmethod
    def moment(self, k: int) -> float:
        """Raw number moment ``E[d^k]`` [m^k], closed form, ``k >= 0``."""

    @abstractmethod
    def cdf(self, d: np.ndarray | float) -> np.ndarray:
        """Cumulative number fraction ``Q0(d)`` of diameters <= ``d`` [m]."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The config spec that rebuilds this distribution with :func:`make_distribution`."""

    @property
    @abstractmethod
    def d_min(self) -> float:
        """Smallest diameter that can be sampled [m]."""

    @property
    @abstractmethod
    def d_max(self) -> float:
        """Largest diameter that can be sampled [m] (``inf`` if unbounded)."""

    def mean(self) -> float:
        """Number-mean diameter ``d10 = E[d]`` [m]."""
        return self.moment(1)

    def std(self) -> float:
        """Standard deviation of the number distribution of ``d`` [m]."""
        m1, m2 = self.moment(1), self.moment(2)
        return math.sqrt(max(m2 - m1 * m1, 0.0))

    def d32(self) -> float:
        """Sauter mean diameter ``d32 = E[d^3] / E[d^2]`` [m]."""
        return self.moment(3) / self.moment(2)

    def mean_volume(self) -> float:
        """Mean particle volume ``pi/6 E[d^3]`` [m^3]."""
        return math.pi / 6.0 * self.moment(3)

    def mean_mass(self, density: float) -> float:
        """Mean particle mass ``rho_p pi/6 E[d^3]`` [kg] for solid density ``density`` [kg/m^3]."""
        density = float(density)
        if not (math.isfinite(density) and density > 0.0):
            raise DistributionError(f"density must be finite and > 0 kg/m^3; got {density!r}")
        return density * self.mean_volume()

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items() if k != "kind")
        return f"{type(self).__name__}({args})"


@register_distribution("mono")
class Mono(SizeDistribution):
    """All particles have the diameter ``d`` [m]."""

    def __init__(self, d: float):
        self.d = _check_positive("d", d)

    def sample(self, n: int, rng: Any = None) -> np.ndarray:
        return np.full(_check_count(n), self.d)

    def moment(self, k: int) -> float:
        return self.d ** k

    def cdf(self, d):
        return np.where(np.asarray(d, dtype=float) >= self.d, 1.0, 0.0)

    @property
    def d_min(self) -> float:
        return self.d

    @property
    def d_max(self) -> float:
        return self.d

    def to_dict(self):
        return {"kind": self.kind, "d": self.d}


def _pdf(x: float) -> float:
    """Standard normal density phi(x); 0 at +-inf."""
    return 0.0 if math.isinf(x) else math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


def _window_probability(alpha: float, beta: float) -> float:
    """Phi(beta) - Phi(alpha), accurate in both tails."""
    if alpha > 0.0:
        return float(special.ndtr(-alpha) - special.ndtr(-beta))
    return float(special.ndtr(beta) - special.ndtr(alpha))


def _sample_standard_truncated(alpha: float, beta: float, n: int,
                               rng: np.random.Generator) -> np.ndarray:
    """Inverse-CDF samples of a standard normal truncated to [alpha, beta], shape (n,).

    The upper tail is handled by reflection (sample -x on [-beta, -alpha]) so that the
    uniform variate never has to resolve 1 - Phi(alpha) near 1.
    """
    sign = 1.0
    if alpha > 0.0:
        alpha, beta, sign = -beta, -alpha, -1.0
    lo, hi = special.ndtr(alpha), special.ndtr(beta)
    u = lo + (hi - lo) * rng.random(n)
    x = special.ndtri(u)
    return sign * np.clip(x, alpha, beta)


def _standardised(bound: float, mu: float, sigma: float) -> float:
    if math.isinf(bound):
        return bound
    return (bound - mu) / sigma


@register_distribution("normal")
class TruncatedNormal(SizeDistribution):
    """Normal distribution of ``d`` with parent ``mean``, ``std`` [m], truncated to
    ``[d_min, d_max]`` [m] (``d_min`` >= 0 keeps diameters physical).

    Moments: recurrence of the truncated normal raw moments, with a = d_min, b = d_max,
    alpha = (a - mu)/sigma, beta = (b - mu)/sigma, Z = Phi(beta) - Phi(alpha):
    ``m_k = (k-1) sigma^2 m_{k-2} + mu m_{k-1} - sigma (b^{k-1} phi(beta) - a^{k-1} phi(alpha)) / Z``
    with ``m_0 = 1``, ``m_{-1} = 0`` (Johnson, Kotz & Balakrishnan, Continuous Univariate
    Distributions vol. 1, §13.10).
    """

    def __init__(self, mean: float, std: float, d_min: float = 0.0, d_max: float = math.inf):
        self.mu = _check_positive("mean", mean)
        self.sigma = _check_positive("std", std)
        self._d_min, self._d_max = _check_bounds(d_min, d_max)
        self._alpha = _standardised(self._d_min, self.mu, self.sigma)
        self._beta = _standardised(self._d_max, self.mu, self.sigma)
        self._z = _window_probability(self._alpha, self._beta)
        if not self._z > 1e-14:
            raise DistributionError(
                f"normal(mean={self.mu!r}, std={self.sigma!r}) has no probability in "
                f"[d_min={self._d_min!r}, d_max={self._d_max!r}] m; move the bounds towards the mean")
        self._moments = self._raw_moments(4)

    def _raw_moments(self, kmax: int) -> list[float]:
        a, b, mu, s, z = self._d_min, self._d_max, self.mu, self.sigma, self._z
        phi_a, phi_b = _pdf(self._alpha), _pdf(self._beta)
        m = [1.0]
        prev2 = 0.0
        for k in range(1, kmax + 1):
            tail_b = 0.0 if phi_b == 0.0 else b ** (k - 1) * phi_b
            tail_a = 0.0 if phi_a == 0.0 else a ** (k - 1) * phi_a
            mk = (k - 1) * s * s * prev2 + mu * m[-1] - s * (tail_b - tail_a) / z
            prev2 = m[-1]
            m.append(mk)
        return m

    def moment(self, k: int) -> float:
        if k < len(self._moments):
            return self._moments[k]
        return self._raw_moments(k)[k]

    def sample(self, n: int, rng: Any = None) -> np.ndarray:
        n, rng = _check_count(n), as_generator(rng)
        x = _sample_standard_truncated(self._alpha, self._beta, n, rng)
        return np.clip(self.mu + self.sigma * x, self._d_min, self._d_max)

    def cdf(self, d):
        x = (np.asarray(d, dtype=float) - self.mu) / self.sigma
        x = np.clip(x, self._alpha, self._beta)
        if self._alpha > 0.0:
            return (special.ndtr(-self._alpha) - special.ndtr(-x)) / self._z
        return (special.ndtr(x) - special.ndtr(self._alpha)) / self._z

    @property
    def d_min(self) -> float:
        return self._d_min

    @property
    def d_max(self) -> float:
        return self._d_max

    def to_dict(self):
        return {"kind": self.kind, "mean": self.mu, "std": self.sigma,
                "d_min": self._d_min, "d_max": self._d_max}


@register_distribution("lognormal")
class LogNormal(SizeDistribution):
    """Log-normal distribution of ``d``: ``ln d ~ N(ln d50, ln sigma_g)``, optionally
    truncated to ``[d_min, d_max]`` [m].

    Give exactly one of ``median`` (parent d50 [m]) or ``mean`` (parent arithmetic mean
    [m], converted with ``d50 = mean exp(-s^2/2)``, s = ln sigma_g); ``sigma_geometric``
    > 1 is the geometric standard deviation.  Moments (truncated log-normal)::

        E[d^k] = exp(k mu + k^2 s^2 / 2) [Phi(beta - k s) - Phi(alpha - k s)] / [Phi(beta) - Phi(alpha)]

    with mu = ln d50, alpha = (ln d_min - mu)/s, beta = (ln d_max - mu)/s.
    """

    def __init__(self, sigma_geometric: float, median: float | None = None,
                 mean: float | None = None, d_min: float = 0.0, d_max: float = math.inf):
        if (median is None) == (mean is None):
            raise DistributionError(
                f"lognormal needs exactly one of 'median' or 'mean' [m]; got median={median!r}, mean={mean!r}")
        sg = float(sigma_geometric)
        if not (math.isfinite(sg) and sg > 1.0):
            raise DistributionError(
                f"sigma_geometric must be finite and > 1 (use kind 'mono' for 1); got {sigma_geometric!r}")
        self.sigma_geometric = sg
        self.s = math.log(sg)
        if median is not None:
            self.median = _check_positive("median", median)
        else:
            self.median = _check_positive("mean", mean) * math.exp(-0.5 * self.s ** 2)
        self._given_mean = None if mean is None else float(mean)
        self._d_min, self._d_max = _check_bounds(d_min, d_max)
        self.mu = math.log(self.median)
        log_min = -math.inf if self._d_min == 0.0 else math.log(self._d_min)
        log_max = math.inf if math.isinf(self._d_max) else math.log(self._d_max)
        self._alpha = _standardised(log_min, self.mu, self.s)
        self._beta = _standardised(log_max, self.mu, self.s)
        self._z = _window_probability(self._alpha, self._beta)
        if not self._z > 1e-14:
            raise DistributionError(
                f"lognormal(median={self.median!r}, sigma_geometric={sg!r}) has no probability in "
                f"[d_min={self._d_min!r}, d_max={self._d_max!r}] m; move the bounds towards the median")

    def moment(self, k: int) -> float:
        ks = k * self.s
        window = _window_probability(self._alpha - ks, self._beta - ks)
        return math.exp(k * self.mu + 0.5 * ks * ks) * window / self._z

    def sample(self, n: int, rng: Any = None) -> np.ndarray:
        n, rng = _check_count(n), as_generator(rng)
        x = _sample_standard_truncated(self._alpha, self._beta, n, rng)
        return np.clip(np.exp(self.mu + self.s * x), self._d_min, self._d_max)

    def cdf(self, d):
        d = np.asarray(d, dtype=float)
        with np.errstate(divide="ignore"):
            x = (np.log(np.maximum(d, 0.0)) - self.mu) / self.s
        x = np.clip(x, self._alpha, self._beta)
        if self._alpha > 0.0:
            return (special.ndtr(-self._alpha) - special.ndtr(-x)) / self._z
        return (special.ndtr(x) - special.ndtr(self._alpha)) / self._z

    @property
    def d_min(self) -> float:
        return self._d_min

    @property
    def d_max(self) -> float:
        return self._d_max

    def to_dict(self):
        out: dict[str, Any] = {"kind": self.kind, "sigma_geometric": self.sigma_geometric}
        if self._given_mean is not None:
            out["mean"] = self._given_mean
        else:
            out["median"] = self.median
        out.update(d_min=self._d_min, d_max=self._d_max)
        return out


@register_distribution("table")
class Table(SizeDistribution):
    """Tabulated cumulative distribution, linear between the nodes.

    ``diameters`` [m], shape (k,), k >= 2, strictly increasing and > 0;
    ``cumulative`` shape (k,), non-decreasing fractions from 0 (first node) to 1 (last).
    ``basis='number'``: ``cumulative`` is Q0(d), the number density q0 is constant on
    each interval [d_j, d_j+1].  ``basis='mass'``: ``cumulative`` is Q3(d), q3 is
    constant on each interval and the sampled number density is q0(d) ∝ q3 / d^3, i.e.
    on interval j the number weight is ``w_j ∝ dQ3_j / (d_j+1 - d_j) (d_j^-2 - d_j+1^-2) / 2``
    and within it d is drawn from the density ∝ d^-3 by inversion,
    ``d = (a^-2 - u (a^-2 - b^-2))^-1/2``.
    """

    def __init__(self, diameters, cumulative, basis: str = "number"):
        d = np.asarray(diameters, dtype=float).ravel()
        q = np.asarray(cumulative, dtype=float).ravel()
        if basis not in ("number", "mass"):
            raise DistributionError(f"basis must be 'number' or 'mass'; got {basis!r}")
        if d.size < 2 or d.size != q.size:
            raise DistributionError(
                f"table needs >= 2 diameters and as many cumulative fractions; got {d.size} and {q.size}")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(q))):
            raise DistributionError("table diameters and cumulative fractions must be finite")
        if d[0] <= 0.0:
            raise DistributionError(f"table diameters must be > 0 m; got {d[0]!r}")
        steps = np.diff(d)
        if np.any(steps <= 0.0):
            j = int(np.argmax(steps <= 0.0))
            raise DistributionError(
                f"table diameters must be strictly increasing; d[{j}]={d[j]!r} >= d[{j + 1}]={d[j + 1]!r}")
        if np.any(np.diff(q) < 0.0):
            j = int(np.argmax(np.diff(q) < 0.0))
            raise DistributionError(
                f"table cumulative fractions must be non-decreasing (monotone); "
                f"Q[{j}]={q[j]!r} > Q[{j + 1}]={q[j + 1]!r}")
        if abs(q[0]) > 1e-6 or abs(q[-1] - 1.0) > 1e-6:
            raise DistributionError(
                f"table cumulative fractions must run from 0 to 1 (fractions, not percent); "
                f"got first={q[0]!r}, last={q[-1]!r}")
        q = (q - q[0]) / (q[-1] - q[0])
        self.basis = basis
        self.diameters = d
        self.cumulative = q
        a, b = d[:-1], d[1:]
        dq = np.diff(q)
        if basis == "number":
            weights = dq
        else:
            density3 = dq / (b - a)
            weights = density3 * 0.5 * (a ** -2 - b ** -2)
        self._weights = weights / weights.sum()
        self._q0_nodes = np.concatenate(([0.0], np.cumsum(self._weights)))
        self._q0_nodes[-1] = 1.0

    def _interval_moment(self, k: int) -> np.ndarray:
        """E[d^k | interval j] for each interval, shape (k-1,)."""
        a, b = self.diameters[:-1], self.diameters[1:]
        if self.basis == "number":
            return (b ** (k + 1) - a ** (k + 1)) / ((k + 1) * (b - a))
        norm = 0.5 * (a ** -2 - b ** -2)
        if k == 2:
            return np.log(b / a) / norm
        return (b ** (k - 2) - a ** (k - 2)) / (k - 2) / norm

    def moment(self, k: int) -> float:
        return float(np.sum(self._weights * self._interval_moment(k)))

    def sample(self, n: int, rng: Any = None) -> np.ndarray:
        n, rng = _check_count(n), as_generator(rng)
        u = rng.random(n)
        nseg = self._weights.size
        j = np.clip(np.searchsorted(self._q0_nodes, u, side="right") - 1, 0, nseg - 1)
        w = self._weights[j]
        frac = np.divide(u - self._q0_nodes[j], w, out=np.zeros(n), where=w > 0.0)
        frac = np.clip(frac, 0.0, 1.0)
        a, b = self.diameters[j], self.diameters[j + 1]
        if self.basis == "number":
            return a + frac * (b - a)
        inv_a2, inv_b2 = a ** -2, b ** -2
        return np.clip((inv_a2 - frac * (inv_a2 - inv_b2)) ** -0.5, a, b)

    def cdf(self, d):
        d = np.clip(np.asarray(d, dtype=float), self.diameters[0], self.diameters[-1])
        nseg = self._weights.size
        j = np.clip(np.searchsorted(self.diameters, d, side="right") - 1, 0, nseg - 1)
        a, b = self.diameters[j], self.diameters[j + 1]
        if self.basis == "number":
            frac = (d - a) / (b - a)
        else:
            frac = (a ** -2 - d ** -2) / (a ** -2 - b ** -2)
        return self._q0_nodes[j] + self._weights[j] * frac

    @property
    def d_min(self) -> float:
        return float(self.diameters[0])

    @property
    def d_max(self) -> float:
        return float(self.diameters[-1])

    def to_dict(self):
        return {"kind": self.kind, "diameters": self.diameters.tolist(),
                "cumulative": self.cumulative.tolist(), "basis": self.basis}


def make_distribution(spec: dict[str, Any] | SizeDistribution) -> SizeDistribution:
    """Build a size distribution from a config dict ``{'kind': name, **params}``.

    A :class:`SizeDistribution` instance is returned unchanged.  Unknown kinds and
    unknown or missing parameters raise :class:`DistributionError` listing the valid ones.
    """
    if isinstance(spec, SizeDistribution):
        return spec
    if not isinstance(spec, dict):
        raise DistributionError(f"size distribution spec must be a dict; got {type(spec).__name__}")
    params = dict(spec)
    kind = params.pop("kind", None)
    valid = ", ".join(sorted(DISTRIBUTIONS))
    if kind is None:
        raise DistributionError(f"size distribution spec needs a 'kind' key; valid kinds: {valid}")
    try:
        cls = DISTRIBUTIONS[kind]
    except (KeyError, TypeError):
        raise DistributionError(f"unknown size distribution kind {kind!r}; valid kinds: {valid}") from None
    sig = inspect.signature(cls.__init__)
    names = [p for p in sig.parameters if p != "self"]
    unknown = sorted(set(params) - set(names))
    if unknown:
        raise DistributionError(
            f"unknown parameter(s) {unknown} for size distribution {kind!r}; valid: {names}")
    missing = [p for p, v in sig.parameters.items()
               if p != "self" and v.default is inspect.Parameter.empty and p not in params]
    if missing:
        raise DistributionError(f"size distribution {kind!r} is missing parameter(s) {missing}")
    return cls(**params)
