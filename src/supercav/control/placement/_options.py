"""Options of :func:`place` / :func:`place_batch` (validated, one-line errors) and the power-of-two scaling
of the problem (solved scaled, gain unscaled by exponent arithmetic)."""

from __future__ import annotations

import numpy as np

from supercav._validate import brief
from supercav.control.placement._common import maxabs, pow2
from supercav.control.placement._result import Placement


# ----------------------------------------------------------------------------- options
def _is_int(v):
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_real(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def check_options(who, methods, method, maxiter, rtol, sweeps, starts, uncontrollable, pole_tol=None):
    """Validate the options of :func:`place` / :func:`place_batch`; one-line ValueErrors."""
    if not isinstance(method, str) or method not in methods:
        raise ValueError(f"{who}: method must be one of {methods}, got {brief(method)}")
    if not _is_int(maxiter) or maxiter < 1:
        raise ValueError(f"{who}: maxiter must be an integer >= 1, got {brief(maxiter)}")
    if not _is_real(rtol) or not 0.0 < float(rtol) < 1.0:
        raise ValueError(f"{who}: rtol must be a number in (0, 1) (relative change that stops an iteration), "
                         f"got {brief(rtol)}")
    if not _is_int(sweeps) or sweeps < 0:
        raise ValueError(f"{who}: sweeps must be an integer >= 0, got {brief(sweeps)}")
    if starts is not None and (not _is_int(starts) or starts < 1):
        raise ValueError(f"{who}: starts must be None or an integer >= 1, got {brief(starts)}")
    if not isinstance(uncontrollable, str) or uncontrollable not in UNCONTROLLABLE:
        raise ValueError(f"{who}: uncontrollable must be one of {UNCONTROLLABLE}, got {brief(uncontrollable)}")
    if pole_tol is not None and (not _is_real(pole_tol) or not float(pole_tol) > 0.0):
        raise ValueError(f"{who}: pole_tol must be a number > 0 (inf: no accuracy warning), got {brief(pole_tol)}")
    return dict(method=method, maxiter=int(maxiter), rtol=float(rtol), sweeps=int(sweeps),
                starts=None if starts is None else int(starts), uncontrollable=uncontrollable,
                pole_tol=None if pole_tol is None else float(pole_tol))


# ----------------------------------------------------------------------------- scaling
def exp2(f):
    """Exponent ``e`` of a power of two ``f = 2^e``."""
    return np.frexp(f)[1] - 1


def system_scales(A, B, poles):
    """Powers of two ``(fa, fb)`` near ``max(max|A_ij|, max|p|)`` and ``max|B_ij|`` (1 where
    zero): the problem is solved for ``A / fa``, ``B / fb``, ``poles / fa`` (exact), where
    every rank, controllability and realness test is relative, and the gain of the user's
    problem is ``K = K_s fa / fb`` (as in scipy's and SLICOT's scaling)."""
    pa = np.max(np.abs(poles), axis=-1, initial=0.0)
    return pow2(np.maximum(maxabs(A), pa)), pow2(maxabs(B))


def _unscale_gain(Ks, fa, fb, where=""):
    """``K = Ks fa / fb`` by exponent arithmetic; ValueError where it leaves the range."""
    sfx = f" ({where})" if where else ""
    with np.errstate(over="ignore", under="ignore"):
        K = np.ldexp(Ks, int(exp2(fa) - exp2(fb)))
    big = float(maxabs(Ks))
    if not np.all(np.isfinite(K)) or (big > 0 and float(maxabs(K)) < np.finfo(float).tiny):
        e10 = (np.log10(big) if big > 0 else 0.0) + np.log10(fa) - np.log10(fb)
        raise ValueError(f"place: the gain is out of floating-point range (|K| about 1e{e10:.0f}; A and the poles "
                         f"are of order {fa:.3g}, B of order {fb:.3g}){sfx}")
    return K


def unscale(pl, A, B, fa, fb):
    """The Placement of the user's problem from that of the scaled one."""
    K = _unscale_gain(pl.K, fa, fb)
    with np.errstate(over="ignore", invalid="ignore"):
        ok = np.all(np.isfinite(A - B @ K))
    if not ok:
        raise ValueError(f"place: the closed loop A - B K overflows the floating-point range (A and the poles "
                         f"of order {fa:.3g}, B of order {fb:.3g})")
    alts = [unscale(a, A, B, fa, fb) for a in pl.alternatives]
    return Placement(**{**pl.__dict__, "K": K, "poles": pl.poles * fa, "requested": pl.requested * fa,
                        "norm_K": float(np.linalg.norm(K / pow2(maxabs(K))) * pow2(maxabs(K))),
                        "alternatives": alts})


#: ``uncontrollable="keep"``: a requested pole within this relative distance of an
#: uncontrollable mode is taken as the request to keep that mode.
KEEP_TOL = 1e-6
UNCONTROLLABLE = ("error", "keep")
