"""Samplers: pseudo-random blocks, scrambled Sobol' and Latin hypercube designs (:mod:`supercav.uncertainty`)."""

from __future__ import annotations

import functools
import warnings

import numpy as np
from scipy.special import ndtr, ndtri

from supercav._validate import brief
from supercav.uncertainty.distributions import UncertaintySpec

__all__ = ["SAMPLERS", "SAMPLE_BLOCK", "check_seed", "sample_uniforms", "sample_values"]

SAMPLERS = ("random", "sobol", "lhs")
#: Samples per block of the ``"random"`` sampler (the unit of its random streams).
SAMPLE_BLOCK = 1024
#: Smallest uniform used by the inverse CDFs (a generator may return exactly 0, whose normal quantile
#: is -inf); 2**-54 is the midpoint of the first interval of 53-bit uniforms.
_U_MIN = 2.0 ** -54
_U_MAX = 1.0 - 2.0 ** -53


def check_seed(seed) -> int:
    """Validate a seed: an integer >= 0."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {brief(seed)}")
    return int(seed)


@functools.lru_cache(maxsize=4)
def _lhs_design(seed: int, n: int, k: int) -> np.ndarray:
    from scipy.stats import qmc  # on first use: scipy.stats costs about half a second to import

    eng = qmc.LatinHypercube(d=k, scramble=True, rng=np.random.default_rng(np.random.SeedSequence(seed)))
    out = eng.random(n)
    out.setflags(write=False)
    return out


def sample_uniforms(seed: int, start: int, stop: int, k: int, sampler: str = "random",
                    n: int | None = None) -> np.ndarray:
    """Uniforms in (0, 1) of samples ``start..stop-1``, shape ``(stop - start, k)`` (module docstring).

    Parameters
    ----------
    seed : int
        Run seed, >= 0.
    start, stop : int
        Sample index range, ``0 <= start <= stop``.
    k : int
        Random parameters.
    sampler : {"random", "sobol", "lhs"}
    n : int, optional
        Run size (needed by ``"lhs"``, whose design depends on it).

    Examples
    --------
    >>> a = sample_uniforms(7, 0, 4, 2)
    >>> b = sample_uniforms(7, 2, 4, 2)
    >>> bool(np.array_equal(a[2:], b))
    True
    """
    seed = check_seed(seed)
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, got {brief(sampler)}")
    if not (0 <= start <= stop):
        raise ValueError(f"sample range must satisfy 0 <= start <= stop, got {start}, {stop}")
    m = stop - start
    if k == 0 or m == 0:
        return np.empty((m, k))
    if sampler == "random":
        B = SAMPLE_BLOCK
        parts = []
        for b in range(start // B, (stop - 1) // B + 1):
            rows = np.empty((B, k))
            for j in range(k):  # one stream per block and parameter: adding a parameter keeps the others' draws
                ss = np.random.SeedSequence(entropy=seed, spawn_key=(b, j))
                rows[:, j] = np.random.default_rng(ss).random(B)
            lo, hi = max(start, b * B) - b * B, min(stop, (b + 1) * B) - b * B
            parts.append(rows[lo:hi])
        out = np.concatenate(parts)
    elif sampler == "sobol":
        from scipy.stats import qmc

        eng = qmc.Sobol(d=k, scramble=True, rng=np.random.default_rng(np.random.SeedSequence(seed)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # balance properties of n != 2^m points: documented
            if start:
                eng.fast_forward(start)
            out = eng.random(m)
    else:
        if n is None or stop > n:
            raise ValueError(f"the lhs sampler needs the run size n >= stop = {stop}, got {brief(n)}")
        out = np.array(_lhs_design(seed, int(n), int(k))[start:stop])
    return np.clip(out, _U_MIN, _U_MAX)


def sample_values(spec: UncertaintySpec, seed: int, start: int, stop: int, sampler: str = "random",
                  n: int | None = None) -> dict:
    """Parameter values of samples ``start..stop-1``: ``{path: ndarray (stop - start,)}``.

    Grid parameters take grid point ``i mod G`` of their Cartesian product (in the order they are
    declared, the last fastest); the random ones map the sampler's uniforms through the inverse CDF.
    """
    rand = spec.random
    u = sample_uniforms(seed, start, stop, len(rand), sampler, n)
    if spec.correlated:
        cols = [[d.path for d in rand].index(p) for p in spec.correlated]
        z = ndtri(u[:, cols])
        L = spec.cholesky
        mixed = np.zeros_like(z)
        for i in range(L.shape[0]):  # row by row with a fixed order: no dependence on the batch
            for j in range(i + 1):
                mixed[:, i] = mixed[:, i] + L[i, j] * z[:, j]
        u[:, cols] = np.clip(ndtr(mixed), _U_MIN, _U_MAX)
    values = {d.path: d.ppf(u[:, j]) for j, d in enumerate(rand)}
    grids = spec.grids
    if grids:
        shape = tuple(len(d.values) for d in grids)
        cell = np.arange(start, stop) % spec.grid_size
        for d, ix in zip(grids, np.unravel_index(cell, shape)):
            values[d.path] = np.asarray(d.values, dtype=float)[ix]
    return {p: values[p] for p in spec.paths}
