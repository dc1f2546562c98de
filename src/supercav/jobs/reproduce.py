"""``supercav reproduce``: the paper end to end on the built-in ``paper`` preset.

Identification of the unprinted parameters, the preset analysed (:func:`supercav.jobs.analyze.analyze`),
Fig. 1 on the printed (33)-(34), the poles behind (37) recovered and (37) placed again, Fig. 2, and
(37) on the nonlinear model with real actuators; beside them, the physics the paper's force laws imply
(:func:`surface_laws`: the open loop under the physical disk cavitator, the drag of the fins).  No
plotting or file output here; see :mod:`supercav.io.report`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from supercav.control import Placement, normal_form_poles, place
from supercav.control.design import DesignSpec
from supercav.eom import PitchModel
from supercav.jobs.analyze import Analysis, run_analysis
from supercav.jobs.identify import Identification, run_identification, matrices_at
from supercav.jobs.hardware import hardware_study
from supercav.jobs.printed import PAPER_A, PAPER_B, PAPER_K, PAPER_K_DECIMALS
from supercav.jobs.spec import Config
from supercav.linearization import PAPER_STATES, LinearModel
from supercav.control.analysis import ClosedLoopSteps, OpenLoop, closed_loop_steps, open_loop
from supercav.trimming import trim
from supercav.vehicle import DISK_CAVITATOR_READING, OperatingPoint, Vehicle, preset

__all__ = ["PAPER_K", "PAPER_K_DECIMALS", "Reproduction", "SurfaceLaws", "run_reproduction", "decimals_match",
           "surface_laws"]


@dataclass(frozen=True)
class SurfaceLaws:
    """What the force laws of the identified vehicle imply, beside the printed matrices.

    Attributes
    ----------
    disk_A, disk_B : ndarray
        The 2-state (32) at the level-flight trim with the physical disk cavitator
        (:data:`supercav.vehicle.DISK_CAVITATOR_READING`) in place of the paper's reading.
    disk_eigenvalues : ndarray
        Eigenvalues of ``disk_A`` [rad/s].
    disk_A_zero : ndarray
        The same at zero deflection and incidence (exactly ``[[0, u0], [0, 0]]``: no heave force from w or q).
    disk_trim_deg : ndarray
        Trim deflections under the disk cavitator [deg].
    paper_eigenvalues : ndarray
        Eigenvalues of the identified model at its own trim with the paper's reading [rad/s].
    fin_coefficient : float
        ``C = C_x0 (1 + sigma)`` of the fins' normal force on their immersed area [-].
    fin_drag_N, thrust_N : float
        Drag of the fins at trim and the trim thrust [N].
    """

    disk_A: np.ndarray
    disk_B: np.ndarray
    disk_eigenvalues: np.ndarray
    disk_A_zero: np.ndarray
    disk_trim_deg: np.ndarray
    paper_eigenvalues: np.ndarray
    fin_coefficient: float
    fin_drag_N: float
    thrust_N: float

    @property
    def fin_drag_share(self) -> float:
        """Fin drag over the trim thrust [-]."""
        return self.fin_drag_N / self.thrust_N


def surface_laws(vehicle: Vehicle, op: OperatingPoint) -> SurfaceLaws:
    """The open loop of ``vehicle`` under the physical disk cavitator, and the drag of its fins at trim.

    The paper's cavitator reading (eq. 3 read in the body frame) turns the force through ``2 alpha + delta``;
    a flat disk carries pressure only and its force stays normal to its face (the law the fins use).
    """
    disk = dataclasses.replace(vehicle, cavitator_reading=DISK_CAVITATOR_READING)
    tp_disk = trim(PitchModel(disk, op))
    A, B = matrices_at(disk, op, "trim")
    A0, _ = matrices_at(disk, op, "zero")
    tp = trim(PitchModel(vehicle, op))
    ev = tp.model.evaluate(tp.x, tp.u)
    Ap, _ = matrices_at(vehicle, op, "trim")
    return SurfaceLaws(A, B, np.linalg.eigvals(A), A0, np.degrees(tp_disk.u), np.linalg.eigvals(Ap),
                       float(tp.model.coefficient), float(-ev.fins.fx), float(tp.thrust))


@dataclass(frozen=True)
class Reproduction:
    """The paper reproduced: identification, preset model, Fig. 1, (37), Fig. 2."""

    identification: Identification
    preset: Analysis  # the identified preset, designed with the recovered poles
    paper_open_loop: OpenLoop  # Fig. 1 on the printed (33)-(34)
    recovered_poles: np.ndarray
    paper_placement: Placement  # on the printed A, B with the recovered poles
    k37_index: int | None  # which of [best] + alternatives rounds to (37); None if none
    k37_max_error: float  # max |K - K(37)| of that candidate
    paper_steps: ClosedLoopSteps  # Fig. 2: printed A, B with the reproduced K
    pole_std: tuple  # (real, imaginary) standard deviation [rad/s] from the rounding of (37)
    hardware: object = None  # HardwareStudy: (37) on the nonlinear model with real actuators
    laws: SurfaceLaws | None = None  # the physical disk cavitator, the fins' drag


def decimals_match(K, K_printed, decimals: int) -> bool:
    """True when ``K`` rounds to ``K_printed`` at ``decimals`` decimals, entry by entry."""
    return bool(np.array_equal(np.round(np.asarray(K), decimals), np.round(np.asarray(K_printed), decimals)))


def run_reproduction(hardware: dict | None = None) -> Reproduction:
    """Run the paper end to end on the built-in ``paper`` preset.

    Parameters
    ----------
    hardware : dict, optional
        Overrides of :data:`supercav.jobs.simulate.HARDWARE_DEFAULTS` for the check of
        (37) on the nonlinear model with real actuators and a sampled controller.

    Returns
    -------
    Reproduction
    """
    vehicle, op = preset("paper")
    ident = run_identification(vehicle, op)
    A, B = PAPER_A.values, PAPER_B.values
    poles, _, pole_std = normal_form_poles(A, B, PAPER_K, decimals=PAPER_K_DECIMALS)
    cfg = Config(vehicle=vehicle, op=op, design=DesignSpec(controller="place", poles=tuple(poles)))
    pre = run_analysis(cfg)
    printed = LinearModel(A, B, PAPER_STATES, pre.model.input_names)   # the printed (33)-(34)
    ol = open_loop(printed, step=np.full(2, cfg.analysis.step), t_end=cfg.analysis.open_loop_t_end)
    pl = place(A, B, poles, state_names=PAPER_STATES, input_names=pre.model.input_names)
    cands = [pl] + list(pl.alternatives)
    idx = next((i for i, c in enumerate(cands) if decimals_match(c.K, PAPER_K, PAPER_K_DECIMALS)), None)
    chosen = cands[idx] if idx is not None else pl
    steps = closed_loop_steps(printed, chosen.K)
    hw = hardware_study(PitchModel(vehicle, op), PAPER_K, printed_plant=(A, B), **(hardware or {}))
    return Reproduction(ident, pre, ol, poles, pl, idx, float(np.max(np.abs(chosen.K - PAPER_K))), steps,
                        pole_std, hw, surface_laws(vehicle, op))
