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

__all__ = ["Analysis", "analyze"]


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

    @property
    def placement(self) -> Placement:
        """The placement result of the design."""
        return self.controller.design


def analyze(cfg: Config) -> Analysis:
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
    poles = cfg.design.resolve_poles(ol.eigenvalues)
    spec = dataclasses.replace(DesignSpec(), controller="place", poles=tuple(poles), feedback_states=PAPER_STATES)
    ctrl = design_controller(full, spec)
    steps = closed_loop_steps(lm.A, lm.B, ctrl.design.K, lm.state_names, lm.input_names, t_end=a.closed_loop_t_end)
    return Analysis(cfg, tp, full, full_num, lm, lm_num, ol, ctrl, steps)
