"""A closed-loop run checked against the range of its model (every closed-loop run, :mod:`supercav.runs`).

Three questions every run answers, so that a run that leaves its model cannot pass for a result:

- **Deflections.**  The peak of each surface deflection [deg], and the first time it leaves the range of
  the force model: the lift coefficient ``C cos(e) sin(e)`` of [Cao2011, eqs. 1, 7] peaks at 45 deg, beyond
  which more deflection gives less force; the same bound (:data:`supercav.trimming.MAX_TRIM_DEFLECTION`) makes
  ``trim`` refuse a trim.  The linear forces of the benchmark [DK2003] have no such peak: for them the
  bound is kept as the edge of their small-angle reading, not a stall, and the check says so
  (:func:`deflection_bound_reason`).
- **The cavity wall, without a planing model.**  The transom immersion ``h' = |d|/R - (R_c - R)/R`` of the
  switching function of :class:`supercav.eom.PitchModel` (``d`` the transom offset from the cavity-section
  centre, recorded as the output ``transom_offset_m``): ``h' > 0`` puts the hull through the cavity wall,
  where a model without a planing force has no force at all.
- **The planing formula's range.**  With a planing model, the first time ``h'`` exceeds
  :data:`PLANING_MAX_IMMERSION`.

Times are those of the recorded samples, linearly interpolated between two records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from supercav.trimming import MAX_TRIM_DEFLECTION

__all__ = ["STATE_UNITS", "MAX_DEFLECTION", "PLANING_MAX_IMMERSION", "RunCheck", "check_run", "first_time_above", "divergence",
           "deflection_bound_reason", "run_outcome"]

#: Largest deflection [rad] inside the range of the surface force model: the 45 deg at which
#: ``C cos(e) sin(e)`` of [Cao2011, eqs. 1, 7] peaks; one bound with the trim's.
MAX_DEFLECTION = MAX_TRIM_DEFLECTION

#: Largest transom immersion ``h'`` [-] (in body radii) inside the range of the planing formula of [DK2003]
#: (after Paryshev; supercav.hydro.planing).  The formula describes the transom planing on one cavity wall:
#: a thin wetted crescent whose force grows with the immersion while the transom stays mostly inside the
#: cavity.  At ``h' = 1`` the immersion equals the body radius (the transom's centre reaches the cavity
#: wall: half of the section is wetted) and at ``h' = 2`` the whole transom is outside the cavity, where
#: nothing of the planing picture remains.  The sources available here print no bound; this reading takes
#: ``h' = 1``, the first point at which the wetted part is no longer the smaller one.
PLANING_MAX_IMMERSION = 1.0


def deflection_bound_reason(components) -> str:
    """Why the +-45 deg deflection bound applies to these components (:class:`supercav.vehicle.Components`)."""
    lim = math.degrees(MAX_DEFLECTION)
    paper = [n for n, c in (("delta_c", components.cavitator), ("delta_f", components.fins)) if c == "paper"]
    linear = [n for n, c in (("delta_c", components.cavitator), ("delta_f", components.fins)) if c != "paper"]
    parts = []
    if paper:
        parts.append(f"{' and '.join(paper)}: C cos e sin e of [Cao2011, eqs. 1, 7] peaks at {lim:g} deg, beyond "
                     "which more deflection gives less force")
    if linear:
        parts.append(f"{' and '.join(linear)}: the linear force of [DK2003] has no such peak; +-{lim:g} deg is kept "
                     "as the edge of its small-angle reading (sin e differs from e by 10 % there), not a stall")
    return "; ".join(parts)


#: Units of the states of :class:`supercav.eom.PitchModel`, for sentences.
STATE_UNITS = {"u": "m/s", "w": "m/s", "q": "rad/s", "theta": "rad", "z": "m"}


def first_time_above(t, y, level: float):
    """First time [s] at which ``y`` exceeds ``level`` (linear between samples), or None."""
    y = np.asarray(y, dtype=float)
    above = y > level
    if not above.any():
        return None
    k = int(np.argmax(above))
    if k == 0:
        return float(t[0])
    frac = (level - y[k - 1]) / (y[k] - y[k - 1])
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def divergence(result, bounds):
    """``(t, state, bound)`` of a stopped run: the first time [s] a state's magnitude passed its divergence
    bound [state units] (linear between the last records, so finer than the step at which the run was
    stopped), or None for a run that completed."""
    if not result.stopped:
        return None
    bounds = np.broadcast_to(np.asarray(bounds, dtype=float), (len(result.state_names),))
    hits = [(first_time_above(result.t, np.abs(result.x[:, k]), bounds[k]), s, float(bounds[k]))
            for k, s in enumerate(result.state_names)]
    hits = [h for h in hits if h[0] is not None]
    if not hits:  # stopped on a non-finite value: the stop time itself
        return float(result.t_stop), "", float("nan")
    return min(hits)


def run_outcome(stopped: bool, left_model_t: float | None) -> str:
    """The outcome of a closed-loop run in the one vocabulary of every command and report: ``"diverged"`` (a
    state passed its bound and the run was stopped), ``"left its model"`` (it ran to its end, but from
    ``left_model_t`` on a deflection, the hull or the planing force was beyond what the model covers: nothing
    after that time is physical) or ``"completed"``."""
    if stopped:
        return "diverged"
    return "left its model" if left_model_t is not None else "completed"


@dataclass(frozen=True)
class RunCheck:
    """What a run did beyond the range of its model.

    Attributes
    ----------
    peak_deflection_deg, peak_command_deg : dict
        Input name -> largest ``|delta|`` of the actual and of the commanded deflection [deg].
    deflection_beyond_t : dict
        Input name -> first time [s] the actual deflection left +-:data:`MAX_DEFLECTION`, or None.
    planing : bool
        The model has a planing force.
    peak_immersion : float or None
        Largest transom immersion ``h'`` [-] (positive: through the cavity wall); None without the output.
    wall_crossing_t : float or None
        Without a planing model: first time [s] with ``h' > 0``.
    planing_beyond_t : float or None
        With a planing model: first time [s] with ``h' >`` :data:`PLANING_MAX_IMMERSION`.
    peak_planing_force_N : float or None
    warnings : tuple of str
        One sentence per finding, with its time.
    """

    peak_deflection_deg: dict
    peak_command_deg: dict
    deflection_beyond_t: dict
    planing: bool
    peak_immersion: float | None
    wall_crossing_t: float | None
    planing_beyond_t: float | None
    peak_planing_force_N: float | None
    warnings: tuple
    deflection_reason: str = ""

    @property
    def left_model_t(self) -> float | None:
        """The first time [s] the run left its model (any of the findings above), or None."""
        times = [t for t in (*self.deflection_beyond_t.values(), self.wall_crossing_t, self.planing_beyond_t)
                 if t is not None]
        return min(times) if times else None

    def as_dict(self) -> dict:
        """JSON-ready fields (None where undefined)."""
        return {"peak_deflection_deg": self.peak_deflection_deg, "peak_command_deg": self.peak_command_deg,
                "deflection_range_deg": math.degrees(MAX_DEFLECTION), "deflection_range_reason": self.deflection_reason,
                "deflection_beyond_range_t_s": self.deflection_beyond_t, "planing_model": self.planing,
                "peak_transom_immersion": self.peak_immersion, "cavity_wall_crossing_t_s": self.wall_crossing_t,
                "planing_validity_immersion": PLANING_MAX_IMMERSION,
                "planing_beyond_validity_t_s": self.planing_beyond_t,
                "peak_planing_force_N": self.peak_planing_force_N, "left_model_t_s": self.left_model_t,
                "warnings": list(self.warnings)}


def check_run(model, result, *, ideal_actuators: bool = False) -> RunCheck:
    """Check one run (:class:`supercav.simulate.response.TimeResponse` of one vehicle) of ``model``.

    Parameters
    ----------
    model : PitchModel
        The simulated model (its planing component and cavity radius at the transom).
    result : TimeResponse
        One run.
    ideal_actuators : bool
        The run had no actuator limits (the warning then says so).
    """
    t = result.t
    lim = math.degrees(MAX_DEFLECTION)
    reason = deflection_bound_reason(model.vehicle.components)
    peak, cmd, beyond, warns = {}, {}, {}, []
    for j, name in enumerate(result.input_names):
        u = np.degrees(np.abs(result.u[:, j]))
        peak[name] = float(u.max())
        cmd[name] = float(np.degrees(np.abs(result.u_command[:, j])).max())
        beyond[name] = first_time_above(t, u, lim)
        if beyond[name] is not None:
            warns.append(f"{name} reached {peak[name]:.4g} deg (beyond +-{lim:g} deg from t = {beyond[name]:.4g} s), "
                         f"outside the range of the surface force model ({reason}): the run after that time is "
                         "not physical"
                         + ("; the actuators are ideal: give [actuators] deflection limits (docs/hardware.md)"
                            if ideal_actuators else ""))
    planing = bool(model.planing)
    imm = wall = beyond_p = force = None
    if "transom_offset_m" in result.outputs:
        h = np.asarray(model.immersion(result.outputs["transom_offset_m"]), dtype=float)
        imm = float(np.max(h))
        if not planing:
            wall = first_time_above(t, h, 0.0)
            if wall is not None:
                warns.append(f"the hull crosses the cavity wall at t = {wall:.4g} s (transom immersion h' > 0, "
                             f"peak h' = {imm:.3g} body radii) in a model without a planing force: the run after "
                             "that time leaves the model")
        else:
            force = float(np.max(np.abs(result.outputs["planing_force_N"])))
            beyond_p = first_time_above(t, h, PLANING_MAX_IMMERSION)
            if beyond_p is not None:
                k = int(np.argmax(np.abs(result.outputs["planing_force_N"])))
                warns.append(f"the planing force leaves the range of its formula at t = {beyond_p:.4g} s (transom "
                             f"immersion h' > {PLANING_MAX_IMMERSION:g} body radius, peak h' = {imm:.3g}); peak "
                             f"planing force {force:.4g} N at t = {t[k]:.4g} s")
    return RunCheck(peak, cmd, beyond, planing, imm, wall, beyond_p, force, tuple(warns), reason)
