"""Linearization about a trim, [Cao2011, eqs. 15-32].

Two independent routes that must agree: the analytic Jacobian assembled from
the force partials (eqs. 18-31, :meth:`supercav.eom.PitchModel.jacobian`) and
central differences of the nonlinear right-hand side with scaled steps.  One
vehicle or N at once: a trim of N samples gives ``A`` of shape ``(N, n, n)``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from supercav._validate import brief, stack_last
from supercav.trimming import TrimPoint

__all__ = ["LinearModel", "linearize", "linearize_about", "PAPER_STATES"]

#: The paper's 2-state model (32): heave velocity and pitch rate.
PAPER_STATES = ("w", "q")


@dataclass(frozen=True)
class LinearModel:
    """``dx/dt = A dx + B du`` about an operating point.

    Attributes
    ----------
    A : ndarray, shape (n, n) or (N, n, n)
    B : ndarray, shape (n, m) or (N, n, m)
    state_names, input_names : tuple of str
    point : TrimPoint or None
        The trim the model was linearized about.
    method : str
        ``"analytic"`` or ``"numeric"``.
    """

    A: np.ndarray
    B: np.ndarray
    state_names: tuple
    input_names: tuple
    point: TrimPoint | None = None
    method: str = "analytic"

    def reduced(self, states) -> "LinearModel":
        """Sub-model on the named states (rows and columns of A, rows of B).

        The paper's model (32) is ``reduced(("w", "q"))``: it holds
        ``Delta theta = 0`` and the speed constant (sec. 3.2).
        """
        try:
            idx = [self.state_names.index(s) for s in states]
        except ValueError:
            raise ValueError(f"unknown state in {brief(states)}; states are {self.state_names}") from None
        return LinearModel(self.A[..., idx, :][..., :, idx].copy(), self.B[..., idx, :].copy(), tuple(states),
                           self.input_names, self.point, self.method)

    @property
    def n_samples(self) -> int | None:
        """N for a batch of linear models, else None."""
        return None if self.A.ndim == 2 else int(self.A.shape[0])

    def to_control(self):
        """python-control ``StateSpace`` with full state output (needs the ``control`` extra)."""
        try:
            import control
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError("LinearModel.to_control needs python-control: pip install 'supercav[control]'") from None
        if self.A.ndim != 2:
            raise ValueError("LinearModel.to_control needs one model, not a batch")
        n = self.A.shape[0]
        return control.ss(self.A, self.B, np.eye(n), np.zeros((n, self.B.shape[1])),
                          states=list(self.state_names), inputs=list(self.input_names),
                          outputs=list(self.state_names))


def _state_scales(point: TrimPoint) -> np.ndarray:
    v = point.model.vehicle
    u0 = point.model.op.speed
    scale = {"u": u0, "w": u0, "q": u0 / v.body.length, "theta": 1.0, "z": v.body.length}
    return stack_last([scale[s] for s in point.model.state_names])


def _warn_near_contact(point: TrimPoint, h_w: float) -> None:
    """Warn when the planing contact boundary lies within one linearization step of the trim."""
    model = point.model
    if not model.planing:
        return
    iw = model.state_names.index("w")
    g0 = np.asarray(model.switching(point.x)) > 0
    for sgn in (-1.0, 1.0):
        x = point.x.copy()
        x[..., iw] += sgn * h_w
        near = (np.asarray(model.switching(x)) > 0) != g0
        if np.any(near):
            where = "" if np.ndim(near) == 0 else f" ({int(np.sum(near))} of {near.size} samples)"
            warnings.warn(
                f"the trim is within one linearization step (dw = {np.max(h_w):.2g} m/s) of the planing contact"
                f" boundary{where}: the linear model is one side of a kink", RuntimeWarning, stacklevel=3)
            return


def linearize(point: TrimPoint, *, method: str = "analytic", states=None) -> LinearModel:
    """Linearize the pitch-plane model about a trim.

    Parameters
    ----------
    point : TrimPoint
        From :func:`supercav.trimming.trim`.
    method : {"analytic", "numeric"}
        ``"analytic"``: eqs. (18)-(32).  ``"numeric"``: central differences
        with steps ``h_i = eps^(1/3) * scale_i`` (scales ``u_0``, ``u_0``,
        ``u_0/L``, 1 rad, ``L`` for the states; 1 rad for the inputs), truncation
        and rounding errors both ~1e-10 relative.
    states : sequence of str, optional
        Keep only these states, e.g. :data:`PAPER_STATES` for the paper's (32).

    Returns
    -------
    LinearModel

    Examples
    --------
    >>> from supercav.vehicle import preset
    >>> from supercav.eom import PitchModel
    >>> from supercav.trimming import trim
    >>> v, op = preset("paper")
    >>> lm = linearize(trim(PitchModel(v, op)), states=PAPER_STATES)
    >>> lm.state_names
    ('w', 'q')
    """
    model = point.model
    if model.delay is not None:
        raise ValueError("the delayed-cavity model (cavity_memory) has no finite-dimensional linearization;"
                         " linearize the same vehicle without cavity memory")
    n = len(model.state_names)
    h0 = np.finfo(float).eps ** (1.0 / 3.0)
    hx = h0 * _state_scales(point)
    if method not in ("analytic", "numeric"):
        raise ValueError(f"method must be 'analytic' or 'numeric', got {brief(method)}")
    _warn_near_contact(point, hx[..., model.state_names.index("w")])
    if method == "analytic":
        A, B = model.jacobian(point.x, point.u)
    else:
        lead = point.x.shape[:-1]
        A = np.empty(lead + (n, n))
        for i in range(n):
            e = np.zeros(lead + (n,))
            e[..., i] = hx[..., i]
            A[..., :, i] = (model.rhs(0.0, point.x + e, point.u) - model.rhs(0.0, point.x - e, point.u)) \
                / (2 * hx[..., i, None])
        B = np.empty(lead + (n, 2))
        for j in range(2):
            e = np.zeros(lead + (2,))
            e[..., j] = h0
            B[..., :, j] = (model.rhs(0.0, point.x, point.u + e) - model.rhs(0.0, point.x, point.u - e)) / (2 * h0)
    lm = LinearModel(A, B, model.state_names, model.input_names, point, method)
    return lm.reduced(states) if states is not None else lm


def linearize_about(model, x, u, *, states=None) -> LinearModel:
    """Analytic linearization (eqs. 18-32) about any point ``(x, u)``, not necessarily an equilibrium.

    The expansion an author linearizing by hand would make about the straight run with zero deflection
    and zero incidence is ``linearize_about(model, model.pack(), [0, 0])``; at a point that is not a trim
    the weight is not balanced there, and the model holds only the partial derivatives.

    Parameters
    ----------
    model : PitchModel
        Vehicle at its operating point.
    x, u : array_like
        State and deflections [SI, rad] of the expansion.
    states : sequence of str, optional
        Keep only these states, e.g. :data:`PAPER_STATES`.

    Returns
    -------
    LinearModel
        With ``point = None`` (not a trim).

    Examples
    --------
    >>> from supercav.vehicle import preset
    >>> from supercav.eom import PitchModel
    >>> m = PitchModel(*preset("paper"))
    >>> lm = linearize_about(m, m.pack(), [0.0, 0.0], states=PAPER_STATES)
    >>> lm.A.shape
    (2, 2)
    """
    if model.delay is not None:
        raise ValueError("the delayed-cavity model (cavity_memory) has no finite-dimensional linearization;"
                         " linearize the same vehicle without cavity memory")
    A, B = model.jacobian(x, u)  # the model's own checks of x and u (a complex x is refused, not cut to its real part)
    lm = LinearModel(A, B, model.state_names, model.input_names, None, "analytic")
    return lm.reduced(states) if states is not None else lm
