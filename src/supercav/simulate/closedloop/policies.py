"""Controller policies: callables ``policy(t, x_measured) -> u_command``.

``t`` is the time [s], ``x_measured`` the measured state (true state plus
the measurement noise of the run) and ``u_command`` the commanded
deflections [rad], one per model input.

The policies here are *batched* (attribute ``batched = True``): called on a
state ``(n,)`` they return ``(m,)``, on states ``(N, n)`` of N runs they
return ``(N, m)``, and ``t`` may then be a float or an array ``(N,)``.  A
policy with per-run data provides ``take(idx)``, the policy of the runs
``idx``.  Every operation acts row by row (the gain product is accumulated
column by column, never by a BLAS matrix product), so that a run's command
does not depend on the other runs of its batch, to the last bit.  Any other
callable is called run by run with 1-D states.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from supercav._validate import brief, finite_array

__all__ = ["LinearStateFeedback", "ConstantPolicy", "linear_state_feedback", "constant_policy",
           "zero_policy", "gain_product"]


def gain_product(K: np.ndarray, dx: np.ndarray, columns=None) -> np.ndarray:
    """``K dx`` for every row of ``dx``, accumulated column by column in a fixed order.

    Parameters
    ----------
    K : ndarray, shape (m, n) or (N, m, n)
        Gain [rad per state unit], shared or one per row.
    dx : ndarray, shape (N, n)
        State deviations [state units].
    columns : sequence of int, optional
        The columns of a shared gain to sum (default all); those of a zero
        column may be left out (a per-row gain sums every column, so that the
        result of a row does not depend on the gains of the others).

    Returns
    -------
    ndarray, shape (N, m)
        ``sum_k K[:, k] dx[:, k]`` summed in the order of ``columns``: the
        bits of a row do not depend on ``N`` (no BLAS, whose blocking does).

    Examples
    --------
    >>> gain_product(np.array([[1.0, 2.0]]), np.array([[3.0, 4.0], [1.0, 0.0]]))
    array([[11.],
           [ 1.]])
    """
    return _transposed_product(_transposed_gain(K), dx.T, columns if K.ndim == 2 else None).T


def _transposed_gain(K: np.ndarray):
    """The gain in the layout of :func:`_transposed_product`: per column ``k`` an array (m, 1)
    (shared) or one array (n, m, N) (per row), so that each operation runs along the rows."""
    if K.ndim == 2:
        return [K[:, k:k + 1].copy() for k in range(K.shape[1])]
    return np.ascontiguousarray(K.transpose(2, 1, 0))


def _transposed_product(Kt, dxT, columns) -> np.ndarray:
    """``(K dx)^T`` (m, N) from the transposed deviations ``dxT`` (n, N), summed column by column."""
    acc = None
    for k in (range(len(Kt)) if columns is None else columns):
        term = Kt[k] * dxT[k]
        acc = term if acc is None else acc + term
    if acc is None:
        m = Kt[0].shape[0] if len(Kt) else 0
        return np.zeros((m, dxT.shape[1]))
    return acc


@dataclass(frozen=True, eq=False)
class LinearStateFeedback:
    """``u = u_trim - K (x - x_trim)`` (design.md convention: closed loop ``A - B K``).

    Attributes
    ----------
    K : ndarray, shape (m, n) or (N, m, n)
        Gain [rad per state unit], shared or one per run.
    x_trim : ndarray, shape (n,) or (N, n)
        Operating state [state units].
    u_trim : ndarray, shape (m,) or (N, m)
        Operating deflections [rad].
    """

    K: np.ndarray
    x_trim: np.ndarray
    u_trim: np.ndarray
    columns: tuple = field(default=None, repr=False)
    batched = True

    def __post_init__(self):
        if self.columns is None and self.K.ndim == 2:
            object.__setattr__(self, "columns", tuple(int(k) for k in np.flatnonzero(np.any(self.K != 0.0, axis=0))))
        shared = self.K.ndim == 2 and self.x_trim.ndim == 1 and self.u_trim.ndim == 1
        # one row with shared data: the same products and sums in the same order on Python floats
        object.__setattr__(self, "_one", (self.K.T[list(self.columns)].tolist(), self.x_trim.tolist(),
                                          self.u_trim.tolist()) if shared else None)
        # the transposed layout of the batched product: every operation runs along the runs
        object.__setattr__(self, "_Kt", _transposed_gain(self.K))
        object.__setattr__(self, "_xt", self.x_trim.T.copy() if self.x_trim.ndim == 2 else self.x_trim[:, None])
        object.__setattr__(self, "_ut", self.u_trim.T.copy() if self.u_trim.ndim == 2 else self.u_trim[:, None])

    @property
    def n_runs(self) -> int | None:
        """Number of runs of the per-run data, or None when everything is shared."""
        for a, nd in ((self.K, 3), (self.x_trim, 2), (self.u_trim, 2)):
            if a.ndim == nd:
                return a.shape[0]
        return None

    def take(self, idx) -> "LinearStateFeedback":
        """The policy of the runs ``idx`` (itself when nothing is per run)."""
        if self.n_runs is None:
            return self
        p = object.__new__(LinearStateFeedback)
        p.__dict__.update(self.__dict__)
        for k, nd in (("K", 3), ("x_trim", 2), ("u_trim", 2)):
            a = getattr(self, k)
            if a.ndim == nd:
                object.__setattr__(p, k, a[idx])
        if self.K.ndim == 3:
            object.__setattr__(p, "_Kt", self._Kt[:, :, idx])
        for k in ("_xt", "_ut"):
            a = getattr(self, k)
            if a.shape[1] != 1:
                object.__setattr__(p, k, a[:, idx])
        return p

    def __call__(self, t, x) -> np.ndarray:
        if type(x) is not np.ndarray or x.dtype != np.float64:
            x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return self(t, x[None, :])[0]
        if self._one is not None and x.shape[0] == 1:
            return np.array([_one_row(self._one, self.columns, x[0].tolist())])
        dxT = x.T - self._xt
        return np.ascontiguousarray((self._ut - _transposed_product(self._Kt, dxT, self.columns)).T)


def _one_row(data, columns, x):
    """:func:`gain_product` of one row with a shared gain, term by term on floats (IEEE double,
    the same operations in the same order as the array form, so the same bits)."""
    Kc, xt, ut = data
    d = [x[k] - xt[k] for k in columns]
    out = []
    for j, u in enumerate(ut):
        acc = None
        for dk, Kk in zip(d, Kc):
            term = dk * Kk[j]
            acc = term if acc is None else acc + term
        out.append(u - (0.0 if acc is None else acc))
    return out


@dataclass(frozen=True, eq=False)
class ConstantPolicy:
    """Open loop: always command ``u`` [rad], shape (m,) or (N, m) (one per run)."""

    u: np.ndarray
    batched = True

    @property
    def n_runs(self) -> int | None:
        return self.u.shape[0] if self.u.ndim == 2 else None

    def take(self, idx) -> "ConstantPolicy":
        return self if self.u.ndim == 1 else ConstantPolicy(self.u[idx])

    def __call__(self, t, x) -> np.ndarray:
        x = np.asarray(x)
        if x.ndim == 1:
            return self.u.copy() if self.u.ndim == 1 else self.u[0].copy()
        return np.broadcast_to(self.u, (x.shape[0], self.u.shape[-1])).copy()


def linear_state_feedback(K, x_trim, u_trim) -> LinearStateFeedback:
    """State feedback ``u = u_trim - K (x - x_trim)``.

    Parameters
    ----------
    K : array_like, shape (m, n) or (N, m, n)
        Gain [rad per state unit], e.g. ``Placement.K`` or an LQR gain; one
        per run for a batch with per-run gains (a gain schedule).
    x_trim : array_like, shape (n,) or (N, n)
        Trim state [state units].
    u_trim : array_like, shape (m,) or (N, m)
        Trim deflections [rad].

    Returns
    -------
    LinearStateFeedback
        Callable on a state ``(n,)`` or on states ``(N, n)``; the product
        ``K (x - x_trim)`` is accumulated column by column
        (:func:`gain_product`), so a run's bits do not depend on its batch.

    Examples
    --------
    >>> p = linear_state_feedback([[2.0, 0.0]], [0.0, 0.0], [0.1])
    >>> p(0.0, np.array([0.5, 1.0]))
    array([-0.9])
    """
    K = finite_array("K", K)
    if K.ndim == 1:
        K = K[None, :]
    if K.ndim not in (2, 3):
        raise ValueError(f"K must be a 2-D gain matrix (inputs x states) or one per run (N x inputs x states),"
                         f" got shape {K.shape}")
    x_trim = finite_array("x_trim", x_trim)
    u_trim = finite_array("u_trim", u_trim)
    if x_trim.ndim not in (1, 2) or u_trim.ndim not in (1, 2):
        raise ValueError(f"x_trim must have shape (n,) or (N, n) and u_trim (m,) or (N, m), got {x_trim.shape}"
                         f" and {u_trim.shape}")
    m, n = u_trim.shape[-1], x_trim.shape[-1]
    if K.shape[-2:] != (m, n):
        raise ValueError(f"K must have shape (len(u_trim), len(x_trim)) = ({m}, {n}), got {K.shape}")
    runs = {a.shape[0] for a, nd in ((K, 3), (x_trim, 2), (u_trim, 2)) if a.ndim == nd}
    if len(runs) > 1:
        raise ValueError(f"K, x_trim and u_trim give different numbers of runs: {sorted(runs)}")
    return LinearStateFeedback(K=K.copy(), x_trim=x_trim.copy(), u_trim=u_trim.copy())


def constant_policy(u) -> ConstantPolicy:
    """Open-loop policy holding the deflections ``u`` [rad] (e.g. the trim), shape (m,) or (N, m)."""
    u = finite_array("u", u)
    if u.ndim not in (1, 2):
        raise ValueError(f"u must have shape (m,) or (N, m), got {u.shape}")
    return ConstantPolicy(u=u.copy())


def zero_policy(n_inputs: int) -> ConstantPolicy:
    """Open-loop policy commanding zero deflection on ``n_inputs`` inputs."""
    if isinstance(n_inputs, bool) or not isinstance(n_inputs, (int, np.integer)) or n_inputs < 1:
        raise ValueError(f"n_inputs must be an integer >= 1, got {brief(n_inputs)}")
    return ConstantPolicy(u=np.zeros(int(n_inputs)))
