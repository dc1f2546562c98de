"""Distributions of uncertain parameters: scipy.stats families by name, truncation, grids (:mod:`supercav.uncertainty`)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from supercav._validate import brief

__all__ = ["Distribution", "UncertaintySpec", "continuous_families", "family_parameters", "TRUNCATION_LIMIT_STD"]

#: A truncation whose bounds both lie farther than this many standard deviations on one side of
#: a normal's mean has (numerically) no probability mass.
TRUNCATION_LIMIT_STD = 30.0


def _interval_mass(frozen, low, high):
    """``(p_low, p_high, upper)``: the probabilities that bound ``[low, high]`` of a frozen distribution.

    Below the median they are the CDF at the bounds (``upper`` False); above it the survival function at
    them (``upper`` True, ``p_low >= p_high``), whose small values keep their digits where the CDF rounds
    to 1 (a normal's CDF is 1 in double precision from 8.3 std above its mean).  The mass is
    ``|p_high - p_low|`` either way."""
    if frozen.cdf(low) > 0.5:
        return frozen.sf(low), frozen.sf(high), True
    return frozen.cdf(low), frozen.cdf(high), False


def _stats():
    """:mod:`scipy.stats`, imported when a distribution first needs it (it costs about half a second: a command
    that refuses its input, or reads no scipy family, does not pay it)."""
    import scipy.stats

    return scipy.stats


@functools.lru_cache(maxsize=1)
def continuous_families() -> tuple:
    """Names of the continuous distribution families of :mod:`scipy.stats`."""
    st = _stats()
    return tuple(sorted(n for n in dir(st) if isinstance(getattr(st, n, None), st.rv_continuous)))


def _family(name: str):
    dist = getattr(_stats(), name, None) if name in continuous_families() else None
    if dist is None:
        raise ValueError(f"unknown distribution {brief(name)}: a continuous family of scipy.stats (e.g. norm, lognorm, "
                         "uniform, gamma, beta, weibull_min) or one of normal, truncnormal, uniform, lognormal, grid")
    return dist


def family_parameters(name: str) -> tuple:
    """The parameter names of a scipy.stats family, in its order: shapes, then ``loc``, ``scale``."""
    dist = _family(name)
    shapes = [s.strip() for s in (dist.shapes or "").split(",") if s.strip()]
    return tuple(shapes) + ("loc", "scale")


@dataclass(frozen=True)
class Distribution:
    """Distribution of one parameter (see the module docstring).

    Attributes
    ----------
    path : str
        Dotted parameter path, e.g. ``"operating_point.speed"``.
    family : str
        A continuous family of :mod:`scipy.stats` (``"norm"``, ``"lognorm"``, ``"gamma"`` ...),
        ``"constant"`` (a spread of zero: ``params = (("value", v),)``) or ``"grid"``.
    params : tuple of (str, float)
        The family's parameters by name (shapes, ``loc``, ``scale``) [parameter unit where it has one].
    low, high : float
        Truncation bounds (``-inf``/``inf``: none).
    values : tuple of float
        Grid points of ``"grid"``.
    """

    path: str
    family: str
    params: tuple = ()
    low: float = -math.inf
    high: float = math.inf
    values: tuple = ()

    def __post_init__(self):
        where = f'[uncertainty."{self.path}"]'
        if self.family == "grid":
            if not self.values or not all(math.isfinite(v) for v in self.values):
                raise ValueError(f"{where}: a grid needs at least one finite value")
            return
        if self.family == "constant":
            if len(self.params) != 1 or self.params[0][0] != "value" or not math.isfinite(self.params[0][1]):
                raise ValueError(f"{where}: a constant needs one finite value")
            if not self.low <= self.params[0][1] <= self.high:
                raise ValueError(f"{where}: the value {self.params[0][1]!r} lies outside [low, high]")
            return
        names = family_parameters(self.family)
        given = [k for k, _ in self.params]
        if given != list(names):
            raise ValueError(f"{where}: {self.family} takes {', '.join(names)} (in that order), got {', '.join(given)}")
        if not all(math.isfinite(v) for _, v in self.params):
            raise ValueError(f"{where}: parameters must be finite, got {dict(self.params)}")
        if math.isnan(self.low) or math.isnan(self.high) or not self.low < self.high:
            raise ValueError(f"{where}: truncation needs low < high, got low = {self.low!r}, high = {self.high!r}")
        frozen = self.frozen
        if not np.isfinite(frozen.mean()) and not np.isfinite(frozen.median()):
            raise ValueError(f"{where}: the parameters {dict(self.params)} are outside the domain of {self.family}")
        with np.errstate(all="ignore"):
            lo, hi, _ = _interval_mass(frozen, self.low, self.high)
        if not (abs(hi - lo) > 0):
            raise ValueError(f"{where}: [low, high] = [{self.low!r}, {self.high!r}] holds no probability of the "
                             f"{self.family} distribution {dict(self.params)}")
        if self.family == "norm" and (self.low > -math.inf or self.high < math.inf):
            m, s = dict(self.params)["loc"], dict(self.params)["scale"]
            zl, zh = (self.low - m) / s, (self.high - m) / s
            if zl > TRUNCATION_LIMIT_STD or zh < -TRUNCATION_LIMIT_STD:
                raise ValueError(f"{where}: the bounds [{self.low!r}, {self.high!r}] lie more than "
                                 f"{TRUNCATION_LIMIT_STD:g} std from the mean {m!r}: no probability mass")

    @property
    def random(self) -> bool:
        """True for the drawn distributions (all but ``grid``)."""
        return self.family != "grid"

    @property
    def frozen(self):
        """The frozen :mod:`scipy.stats` distribution (untruncated)."""
        if self.family in ("grid", "constant"):
            raise ValueError(f"{self.path}: a {self.family} has no scipy.stats distribution")
        return _family(self.family)(**dict(self.params))

    def ppf(self, u) -> np.ndarray:
        """Inverse CDF of the (truncated) distribution at uniforms ``u`` in (0, 1), vectorised."""
        u = np.asarray(u, dtype=float)
        if self.family == "constant":
            return np.full_like(u, self.params[0][1])
        if self.family == "grid":
            raise ValueError(f"{self.path}: a grid is not drawn")
        if self.family == "norm":  # the normal's own quantile function: exact in the tails
            m, s = dict(self.params)["loc"], dict(self.params)["scale"]
            if self.low == -math.inf and self.high == math.inf:
                return ndtri(u) * s + m
            zl, zh = (self.low - m) / s, (self.high - m) / s
            if zl > 0.0:  # the upper tail: through the survival function, ndtr(zl) would round to 1
                sl, sh = ndtr(-zl), ndtr(-zh)
                # sh + (sl - sh) (1 - u): 1 - u is exact for u >= 1/2, so the top uniforms keep their digits
                return np.clip(-ndtri(sh + (sl - sh) * (1.0 - u)) * s + m, self.low, self.high)
            pl, ph = ndtr(zl), ndtr(zh)
            return np.clip(ndtri(pl + (ph - pl) * u) * s + m, self.low, self.high)
        if self.low == -math.inf and self.high == math.inf:  # closed forms of scipy's own ppf (no overhead)
            prm = dict(self.params)
            if self.family == "lognorm":
                return np.exp(ndtri(u) * prm["s"]) * prm["scale"] + prm["loc"]
            if self.family == "uniform":
                return u * prm["scale"] + prm["loc"]
        f = self.frozen
        if self.low == -math.inf and self.high == math.inf:
            return f.ppf(u)
        pl, ph, upper = _interval_mass(f, self.low, self.high)
        if upper:  # pl, ph are survival probabilities: the inverse survival function keeps the tail's digits
            return np.clip(f.isf(ph + (pl - ph) * (1.0 - u)), self.low, self.high)  # as for the normal
        return np.clip(f.ppf(pl + (ph - pl) * u), self.low, self.high)  # clip: rounding only

    def quantile(self, q: float) -> float:
        """The ``q`` quantile [parameter unit] (for a grid: its smallest value at q < 0.5, else its largest)."""
        if self.family == "grid":
            return float(min(self.values) if q < 0.5 else max(self.values))
        return float(self.ppf(np.array([q]))[0])

    @property
    def lower_end(self) -> float:
        """The smallest value a draw can take (``-inf`` for an unbounded family)."""
        if self.family == "grid":
            return float(min(self.values))
        if self.family == "constant":
            return float(self.params[0][1])
        return float(max(self.low, self.frozen.support()[0]))

    def describe(self) -> dict:
        """JSON-ready description (the TOML form of :func:`supercav.io.config.dumps_config`)."""
        if self.family == "grid":
            return {"distribution": "grid", "values": list(self.values)}
        d = {"distribution": self.family, **dict(self.params)}
        if self.low > -math.inf:
            d["low"] = self.low
        if self.high < math.inf:
            d["high"] = self.high
        return d


@dataclass(frozen=True)
class UncertaintySpec:
    """The uncertain parameters, in declaration order.

    Attributes
    ----------
    distributions : tuple of Distribution
    correlated : tuple of str
        Random parameters drawn with the correlation of ``correlation`` (a Gaussian copula: the
        normal scores of their uniforms are mixed by the Cholesky factor).
    correlation : tuple of tuple of float
        Correlation matrix of their normal scores, symmetric positive definite, unit diagonal.
    """

    distributions: tuple = ()
    correlated: tuple = ()
    correlation: tuple = ()

    def __post_init__(self):
        paths = [d.path for d in self.distributions]
        if len(set(paths)) != len(paths):
            raise ValueError("[uncertainty]: a parameter is listed twice")
        if self.correlated:
            rand = [d.path for d in self.distributions if d.random]
            bad = [p for p in self.correlated if p not in rand]
            if bad:
                raise ValueError(f"[uncertainty.correlation]: {brief(bad)} are not random parameters of [uncertainty]")
            if len(set(self.correlated)) != len(self.correlated):
                raise ValueError("[uncertainty.correlation]: a parameter is listed twice")
            k = len(self.correlated)
            rows = self.correlation
            if len(rows) != k or not all(isinstance(r, (list, tuple, np.ndarray)) and len(r) == k for r in rows):
                raise ValueError(f"[uncertainty.correlation]: matrix must be {k}x{k} finite numbers (a row and a "
                                 f"column per listed parameter), got {brief(rows)}")
            C = np.asarray(rows, dtype=float)
            if not np.all(np.isfinite(C)) or np.any(np.abs(C) > 1.0):
                raise ValueError(f"[uncertainty.correlation]: matrix must be {k}x{k} finite numbers in [-1, 1] "
                                 f"(correlations; positive definite), got {brief(rows)}")
            if not np.allclose(C, C.T, rtol=0, atol=1e-12) or not np.allclose(np.diag(C), 1.0, rtol=0, atol=1e-12):
                raise ValueError("[uncertainty.correlation]: matrix must be symmetric with a unit diagonal")
            if np.min(np.linalg.eigvalsh(C)) <= 1e-12:
                raise ValueError("[uncertainty.correlation]: matrix must be positive definite "
                                 "(every correlation in (-1, 1) and consistent)")

    @property
    def cholesky(self) -> np.ndarray:
        """Lower Cholesky factor of the correlation matrix (empty without correlation)."""
        return np.linalg.cholesky(np.asarray(self.correlation, dtype=float)) if self.correlated else np.zeros((0, 0))

    @property
    def paths(self) -> tuple:
        return tuple(d.path for d in self.distributions)

    @property
    def random(self) -> tuple:
        return tuple(d for d in self.distributions if d.random)

    @property
    def grids(self) -> tuple:
        return tuple(d for d in self.distributions if not d.random)

    @property
    def grid_size(self) -> int:
        """Number of points of the Cartesian product of the grids (1 without grids)."""
        return int(np.prod([len(d.values) for d in self.grids])) if self.grids else 1
