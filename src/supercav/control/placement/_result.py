"""Results of the placement engine: :class:`Placement`, :class:`BatchPlacement`, :class:`Robustness`
(with :func:`robustness`), and the figures every result carries."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from supercav.control.placement._common import check_real, rel_error
from supercav.control.placement._special import stability_radius


@dataclass(frozen=True)
class Robustness:
    """Robustness figures of a closed loop ``A_cl = A - B K``.

    Attributes
    ----------
    eig_cond : ndarray, shape (n,)
        Eigenvalue condition numbers ``||x_i|| ||y_i|| / |y_i^H x_i|`` [Wilkinson1965].
    departure : float
        Henrici departure from normality ``sqrt(||A_cl||_F^2 - sum |l_i|^2)``, computed
        as the Frobenius norm of the strictly upper part of the complex Schur form.
    departure_rel : float
        ``departure / ||A_cl||_F`` (0: normal).
    stability_radius : float
        Complex stability radius ``min_w sigma_min(i w I - A_cl)`` [1/s]: the smallest
        complex perturbation (2-norm) that makes ``A_cl`` unstable; 0 if not Hurwitz.
    """

    eig_cond: np.ndarray
    departure: float
    departure_rel: float
    stability_radius: float


def robustness(A_cl) -> Robustness:
    """Eigenvalue condition numbers, departure from normality and stability radius.

    Parameters
    ----------
    A_cl : array_like, shape (n, n)
        Closed-loop state matrix ``A - B K`` [1/s].

    Returns
    -------
    Robustness

    Examples
    --------
    >>> r = robustness([[-1.0, 0.0], [0.0, -2.0]])
    >>> round(r.stability_radius, 12), r.departure_rel
    (1.0, 0.0)
    """
    A_cl = check_real("A_cl", A_cl)
    if A_cl.ndim != 2 or A_cl.shape[0] != A_cl.shape[1] or A_cl.size == 0:
        raise ValueError(f"A_cl must be a non-empty square matrix, got shape {A_cl.shape}")
    if not np.all(np.isfinite(A_cl)):
        raise ValueError("A_cl contains NaN or inf")

    w, vl, vr = sla.eig(A_cl, left=True, right=True)
    den = np.abs(np.sum(vl.conj() * vr, axis=0))
    ec = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / np.maximum(den, np.finfo(float).tiny)
    fro = np.linalg.norm(A_cl)
    dep = henrici(A_cl)
    return Robustness(eig_cond=ec, departure=dep, departure_rel=float(dep / fro) if fro > 0 else 0.0,
                      stability_radius=stability_radius(A_cl))


@dataclass(frozen=True)
class Placement:
    """Result of :func:`place` for ``u = -K x`` (closed loop ``A - B K``).

    Attributes
    ----------
    K : ndarray, shape (m, n)
        Gain [input units per state unit].
    poles : ndarray, shape (n,)
        Achieved ``eig(A - B K)``, matched one to one to ``requested`` [rad/s].
    requested : ndarray, shape (n,)
        Requested poles in the user's order (conjugates made exact) [rad/s].
    X : ndarray, shape (n, n)
        Closed-loop eigenvectors, unit 2-norm columns, column i for ``requested[i]``.
    cond_X : float
        ``kappa_2(X)``; the poles move at most ``cond_X ||dA||_2`` under a perturbation
        ``dA`` of the closed loop (Bauer-Fike).
    norm_K : float
        ``||K||_F``.
    pole_error : float
        ``max_i |poles_i - p_i| / |p_i|`` for the poles ``p`` as the user gave them (before
        near-real poles are made real and conjugates exact); a requested pole that is
        numerically zero at the scale of the system (``|p_i| <= n eps s``, ``s`` the
        larger of ``max |A_jk|`` and ``max |p|``) is measured against ``s`` instead.
    iterations : int
        KNV sweeps plus refinement iterations.
    converged : bool
    method : str
        The method actually used: ``"robust"``, ``"knv"``, ``"normal"``, ``"unique"``
        (rank(B) = 1) or ``"schur"``.
    alternatives : list of Placement
        Other equally robust gains (same ``cond_X``), ranked by ``||K||_F``.
    note : str
    start_cond_X : float
        ``kappa_2`` of the starting point of the iteration.
    eig_cond : ndarray, shape (n,)
        Eigenvalue condition numbers, ``||y_i||`` for unit ``x_i`` and ``Y = X^-1``.
    departure_rel : float
        Henrici departure from normality of ``A - B K`` over its Frobenius norm.
    state_names, input_names : tuple of str
        Names of the states (columns of ``K``) and inputs (rows of ``K``); empty when the caller gave
        none (:func:`supercav.control.placement.place` takes them, e.g. from a ``LinearModel``).
    """

    K: np.ndarray
    poles: np.ndarray
    requested: np.ndarray
    X: np.ndarray
    cond_X: float
    norm_K: float
    pole_error: float
    iterations: int
    converged: bool
    method: str
    alternatives: list = field(default_factory=list)
    note: str = ""
    start_cond_X: float = float("nan")
    eig_cond: np.ndarray = field(default_factory=lambda: np.zeros(0))
    departure_rel: float = float("nan")
    state_names: tuple = ()
    input_names: tuple = ()

    def closed_loop(self, A, B) -> np.ndarray:
        """``A - B K`` (``B`` of shape (n, m) or (n,))."""
        return np.asarray(A, float) - np.atleast_2d(np.asarray(B, float).T).T @ self.K

    def robustness(self, A, B) -> Robustness:
        """:func:`robustness` of ``A - B K``, including the stability radius."""
        return robustness(self.closed_loop(A, B))

    def backward_error(self, A, B) -> float:
        """Pole backward error ``max_i sigma_min(A_cl - p_i I) / ||A_cl||_2``, ``A_cl = A - B K``.

        Each requested pole ``p_i`` is an exact eigenvalue of a matrix this close
        (relative, 2-norm) to ``A_cl``.  Unlike :attr:`pole_error`, which is measured
        with the computed eigenvalues and so cannot drop below their rounding, about
        ``eps c_i ||A_cl||_2 / |p_i|`` for eigenvalue condition number ``c_i``, it
        reaches the unit roundoff for a gain placed to working precision.
        """
        Acl = self.closed_loop(A, B)
        nrm = max(float(np.linalg.norm(Acl, 2)), np.finfo(float).tiny)
        eye = np.eye(Acl.shape[0])
        return max(float(np.linalg.svd(Acl - z * eye, compute_uv=False)[-1]) for z in self.requested) / nrm


@dataclass(frozen=True)
class BatchPlacement:
    """Result of :func:`place_batch`: ``K`` (N,m,n), ``poles`` (N,n) matched to the
    requests, ``cond_X`` (N,), ``pole_error`` (N,), ``converged`` (N,), ``method`` (N,)."""

    K: np.ndarray
    poles: np.ndarray
    cond_X: np.ndarray
    pole_error: np.ndarray
    converged: np.ndarray
    method: np.ndarray


def eig_figures(X):
    try:
        Y = np.linalg.inv(X)
    except np.linalg.LinAlgError:           # exactly dependent eigenvectors (a defective loop)
        return np.full(X.shape[1], np.inf)
    return np.linalg.norm(Y, axis=1)


def henrici(Acl):
    """Henrici departure from normality ``||N||_F``, ``N`` the strictly upper part of the
    complex Schur form (no cancellation, unlike ``sqrt(||A||_F^2 - sum |l|^2)``)."""

    T, _ = sla.schur(Acl, output="complex")
    return float(np.linalg.norm(np.triu(T, 1)))


def departure(Acl, w):
    fro = np.linalg.norm(Acl)
    return float(henrici(Acl) / fro) if fro > 0 else 0.0


def make(A, B, K, X, p, perm, w_int, q, kap, k0, its, conv, method, note, alts=()):
    """A Placement (scaled problem) from internal-order results; ``q`` the poles as given."""
    inv = np.empty_like(perm)
    inv[perm] = np.arange(perm.size)
    Xu = X[:, inv]
    wu = w_int[inv]
    Acl = A - B @ K
    ec = eig_figures(Xu) if np.isfinite(kap) else np.full(p.size, np.inf)
    return Placement(K=K, poles=wu, requested=p, X=Xu, cond_X=float(kap), norm_K=float(np.linalg.norm(K)),
                     pole_error=float(rel_error(wu[None], q[None])[0]), iterations=int(its), converged=bool(conv),
                     method=method, alternatives=list(alts), note=note, start_cond_X=float(k0), eig_cond=ec,
                     departure_rel=departure(Acl, wu))


def checks(pl, pole_tol):
    """Warning texts (kind, message) for non-convergence and pole accuracy."""
    out = []
    if not pl.converged:
        out.append(("conv", f"place: {pl.method} iteration did not converge in {pl.iterations} iterations; "
                            f"kappa_2(X) reached {pl.cond_X:.6g} (start {pl.start_cond_X:.6g}); raise maxiter "
                            f"or loosen rtol"))
    if not pl.pole_error <= pole_tol:
        out.append(("acc", f"place: poles placed only to relative accuracy {pl.pole_error:.2e} "
                           f"(pole_tol {pole_tol:.1e}; kappa_2(X) = {pl.cond_X:.3g}, method {pl.method})"))
    return out
