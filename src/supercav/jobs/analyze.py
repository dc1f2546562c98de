"""``supercav analyze``: trim -> linearize (analytic and numeric) -> robust placement -> steps.

The paper's 2-state model (32) on ``(w, q)`` of any vehicle: open-loop eigenvalues, controllability and
the response to the configured input step (Fig. 1), the requested poles (``[design] poles``, or a
damped pair of ``natural_frequency`` and ``damping``) placed robustly, and the closed-loop unit steps
with their exact metrics (Fig. 2).  Typed spec in (:class:`supercav.jobs.spec.Config`), typed result out.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from supercav.control.design import Controller, DesignSpec, design_controller
from supercav.control.placement import Placement
from supercav.eom import PitchModel
from supercav.jobs.spec import Config
from supercav.linearization import PAPER_STATES, LinearModel, linearize
from supercav.control.analysis import ClosedLoopSteps, OpenLoop, closed_loop_steps, open_loop
from supercav.trimming import TrimPoint, trim

__all__ = ["Analysis", "run_analysis"]


@dataclass(frozen=True)
class Analysis:
    """Everything ``supercav analyze`` computes for one vehicle."""

    config: Config
    trim: TrimPoint
    full: LinearModel
    full_numeric: LinearModel
    model: LinearModel  # 2-state (w, q), analytic
    model_numeric: LinearModel
    open_loop: OpenLoop
    controller: Controller  # robust placement on (w, q)
    steps: ClosedLoopSteps
    #: Where the placed poles come from: given in ``[design] poles``, or the damped pair and its rule.
    poles_source: str = ""
    #: The configuration's own controller when it is not a placement, which ``analyze`` does not analyse (None:
    #: the configuration asks for the placement analysed here).
    configured_controller: str | None = None

    @property
    def placement(self) -> Placement:
        """The placement result of the design."""
        return self.controller.design


def run_analysis(cfg: Config) -> Analysis:
    """Trim, linearize (analytic and numeric), place the poles on ``(w, q)``, step the closed loop.

    Parameters
    ----------
    cfg : Config
        Vehicle, operating point, the pole request (``cfg.design``) and the windows (``cfg.analysis``).

    Returns
    -------
    Analysis
    """
    vehicle = cfg.vehicle.without_cavity_memory()
    tp = trim(PitchModel(vehicle, cfg.op))
    full = linearize(tp)
    full_num = linearize(tp, method="numeric")
    lm, lm_num = full.reduced(PAPER_STATES), full_num.reduced(PAPER_STATES)
    a = cfg.analysis
    ol = open_loop(lm.A, lm.B, lm.state_names, lm.input_names, step=np.full(2, a.step), t_end=a.open_loop_t_end)
    d = cfg.design
    poles = d.resolve_poles(ol.eigenvalues)
    spec = dataclasses.replace(DesignSpec(), controller="place", poles=tuple(poles), feedback_states=PAPER_STATES)
    ctrl = design_controller(full, spec)
    steps = closed_loop_steps(lm.A, lm.B, ctrl.design.K, lm.state_names, lm.input_names, t_end=a.closed_loop_t_end)
    return Analysis(cfg, tp, full, full_num, lm, lm_num, ol, ctrl, steps, _poles_source(d, ol.eigenvalues),
                    _configured(d))


def _poles_source(d: DesignSpec, eigenvalues) -> str:
    """Where the placed poles come from, in words (the rule of :meth:`DesignSpec.resolve_poles`)."""
    if d.poles is not None:
        return "given in [design] poles"
    if d.natural_frequency is not None:
        wn = f"natural frequency {d.natural_frequency:.6g} rad/s ([design] natural_frequency)"
    else:
        big = float(np.max(np.abs(eigenvalues)))
        wn = (f"natural frequency {2.0 * big:.6g} rad/s (the default rule: twice the largest open-loop eigenvalue "
              f"magnitude, {big:.6g} rad/s)")
    return f"the damped pair of {wn} and damping {d.damping:g} ([design] damping, default 0.7)"


def _configured(d: DesignSpec) -> str | None:
    """The configuration's controller when it is not the placement ``analyze`` makes, in words."""
    if d.controller == "place":
        return None
    what = {"gain": "the gain given in [design]", "lqr": "an LQR design", "none": "no feedback",
            "schedule": f"the gain schedule {d.schedule}"}[d.controller]
    fb = f" on {', '.join(d.feedback_states)}" if d.feedback_states else ""
    return (f"the configuration's controller ({d.controller}: {what}{fb}) is not what analyze analyses: analyze "
            "places the poles of the paper's 2-state model on (w, q); simulate, montecarlo and schedule use the "
            "configured controller")
