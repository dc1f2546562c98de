"""``supercav analyze``: trim -> linearize (analytic and numeric) -> the configured controller -> steps.

The paper's 2-state model (32) on ``(w, q)`` of any vehicle: open-loop eigenvalues, controllability and
the response to the configured input step (Fig. 1); the controller the configuration asks for (``[design]``
and ``[simulation] controller``, :func:`supercav.control.design.design_controller`, as every other command:
robust placement of the ``[design]`` poles or of the damped pair of ``natural_frequency`` and ``damping``,
LQR, a given gain, a gain schedule at the operating point, or none); and the closed loop on its feedback
states, with the unit steps and their exact metrics (Fig. 2) when it is stable.  Typed spec in
(:class:`supercav.jobs.spec.Config`), typed result out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from supercav.control.design import Controller, design_controller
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
    controller: Controller  # the configured controller
    steps: ClosedLoopSteps | None  # None: the closed loop on the feedback states is not asymptotically stable
    #: Where the controller's poles, gain or weights come from, in words.
    source: str = ""
    #: The closed loop on the controller's feedback states (the model the steps are of).
    closed_loop: LinearModel | None = None
    #: Why there are no steps (an unstable closed loop), or "".
    steps_note: str = ""

    @property
    def placement(self) -> Placement | None:
        """The placement result of a ``"place"`` design (None for the other controllers)."""
        return self.controller.design if self.controller.name == "place" else None


def run_analysis(cfg: Config, *, schedule=None) -> Analysis:
    """Trim, linearize (analytic and numeric), design the configured controller, step its closed loop.

    Parameters
    ----------
    cfg : Config
        Vehicle, operating point, the controller (``cfg.design``) and the windows (``cfg.analysis``).
    schedule : GainSchedule, optional
        The gain schedule of ``cfg.design.controller = "schedule"``, read.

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
    ol = open_loop(lm, step=np.full(2, a.step), t_end=a.open_loop_t_end)
    d = cfg.design
    ctrl = design_controller(full, d, schedule=schedule)
    sub = full.reduced(ctrl.feedback_states)
    Ks = ctrl.feedback_gain
    poles = np.linalg.eigvals(sub.A - sub.B @ Ks)
    steps, note = None, ""
    if np.all(poles.real < 0):
        steps = closed_loop_steps(sub, Ks, t_end=a.closed_loop_t_end)
    else:
        worst = poles[np.argmax(poles.real)]
        note = (f"the closed loop on {', '.join(sub.state_names)} is not asymptotically stable (pole "
                f"{worst.real:.6g}{worst.imag:+.6g}j rad/s): it has no step response to measure")
    return Analysis(cfg, tp, full, full_num, lm, lm_num, ol, ctrl, steps, controller_source(d, ctrl, sub), sub, note)


def controller_source(d, ctrl: Controller, sub: LinearModel) -> str:
    """Where the controller's poles, gain or weights come from, in words."""
    fb = ", ".join(ctrl.feedback_states)
    fb_src = "[design] feedback_states" if d.feedback_states else "the default feedback states"
    if ctrl.name == "place":
        if d.poles is not None:
            src = "the poles given in [design] poles"
        elif d.natural_frequency is not None:
            src = (f"the damped pair of natural frequency {d.natural_frequency:.6g} rad/s ([design] natural_frequency) "
                   f"and damping {d.damping:g} ([design] damping, default 0.7)")
        else:
            src = "the poles of the default LQR design (Bryson's rule weights): no [design] poles or natural_frequency"
        return f"robust pole placement on {fb} ({fb_src}) of {src}"
    if ctrl.name == "lqr":
        w = ("the [design] lqr_q and lqr_r weights" if d.lqr_q is not None or d.lqr_r is not None else
             "Bryson's rule weights (the default)")
        return f"LQR on {fb} ({fb_src}) with {w}"
    if ctrl.name == "gain":
        return f"the gain given in [design] gain on {fb} ({fb_src})"
    if ctrl.name == "schedule":
        return f"the gain schedule {d.schedule} at the operating point, on {fb}"
    return "no feedback: the deflections held at trim"
