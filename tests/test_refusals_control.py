"""Refusals of the control layer and of the model modules, each checked by its whole message:

- :mod:`supercav.control.core` (``controllability``, ``place``, ``normal_form_poles``, ``lqr``,
  ``loop_margins``) and the placement engine (:func:`supercav.control.placement.place`,
  ``place_batch``, ``robustness``): shapes, realness, finiteness, every option, pole counts and
  pairing, uncontrollable and repeated poles, partial placement, a gain out of range;
- :mod:`supercav.control.design`, :mod:`supercav.control.schedule`, :mod:`supercav.control.analysis`:
  the design spec, the controller, gain files and gain schedules, the grid of a schedule, sampled loops,
  step metrics and the frozen-time verdict;
- the model: :mod:`supercav.vehicle` (every parameter dataclass, the vehicle's geometry checks, the
  presets), :mod:`supercav.hydro` (cavity coefficients and radius, fin area, surface readings),
  :mod:`supercav.eom` (the model's cavity checks and the state and input checks),
  :mod:`supercav.trimming` and :mod:`supercav.linearization`.

Why whole messages: a refusal is user-facing behaviour, and the project's rule is one line that names
the field, the value, the unit and what is allowed.  A partial ``match=`` still passes when a mutation
wraps, upper-cases or drops a piece of the text, so each case states the exact message and the exact
exception type (``ValueError`` itself, ``TypeError`` or ``TrimError`` where the code raises those).
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from supercav.control.analysis import (closed_loop_steps, frozen_time_stability, sampled_closed_loop,
                                       sampled_period_limit)
from supercav.control.core import controllability, loop_margins, lqr, normal_form_poles
from supercav.control.placement import place
from supercav.control.design import Controller, DesignSpec, controller_from_data, design_controller
from supercav.control.placement import place as engine_place
from supercav.control.placement import place_batch, robustness
from supercav.control.schedule import (GainSchedule, ScheduledStateFeedback, build_schedule, linear_grid,
                                       schedule_from_data)
from supercav.eom import PitchModel
from supercav.hydro.cavity import BenchmarkCavity, CavityModel, cavity_radius
from supercav.hydro.fins import span_for_area
from supercav.hydro.surface import SurfaceReading
from supercav.linearization import LinearModel, linearize, linearize_about
from supercav.trimming import TrimError, trim
from supercav.vehicle import (Body, Cavitator, Components, Fins, MassProperties, OperatingPoint, Vehicle,
                              Water, preset)


def case(id_, call, message, exc=ValueError):
    return pytest.param(call, exc, message, id=id_)


def check_refusal(call, exc, message):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # accuracy and convergence warnings of the engine are not the point
        with pytest.raises(exc) as err:
            call()
    assert err.type is exc
    assert str(err.value) == message


# -- small systems -------------------------------------------------------------------------------------

#: Double integrator with one input (controllable).
A0 = [[0.0, 1.0], [0.0, 0.0]]
B0 = [[0.0], [1.0]]
#: Two real modes, the input reaching only the first: the mode at 2 is uncontrollable.
A_UNC = [[1.0, 0.0], [0.0, 2.0]]
B_UNC = [[1.0], [0.0]]
#: Three real modes, the input reaching the first two: the mode at 5 is uncontrollable.
A_KEEP = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 5.0]]
B_KEEP = [[1.0], [1.0], [0.0]]
#: Two states, two independent inputs (rank(B) = n: the normal closed loop of the 2 x 2 fast path).
A_FULL = np.array([[1.0, 2.0], [3.0, 4.0]])
B_FULL = np.array([[1.0, 0.5], [0.2, 1.0]])


# -- supercav.control.core and the placement engine --------------------------------------------------

CORE = [
    case("controllability-a-vector", lambda: controllability([1.0, 2.0], B0),
         "A must be 2-dimensional, got shape (2,)"),
    case("controllability-a-nan", lambda: controllability([[0.0, math.nan], [0.0, 0.0]], B0),
         "A contains NaN or inf"),
    case("controllability-a-not-square", lambda: controllability([[0, 1, 0], [0, 0, 1]], B0),
         "A must be square, got shape (2, 3)"),
    case("controllability-b-rows", lambda: controllability(A0, [[1.0], [0.0], [0.0]]),
         "B must have 2 rows like A, got shape (3, 1)"),
    case("controllability-b-3d", lambda: controllability(A0, np.zeros((2, 1, 1))),
         "B must have 2 rows like A, got shape (2, 1, 1)"),
    case("controllability-a-complex", lambda: controllability([[0, 1j], [0, 0]], B0),
         "A must be real: it has imaginary parts up to 1 (state feedback for complex systems is not "
         "supported)"),
    case("controllability-b-inf", lambda: controllability(A0, [[math.inf], [1.0]]),
         "B contains NaN or inf"),
    case("controllability-tol-negative", lambda: controllability(A0, B0, tol=-1e-10),
         "tol must be a number >= 0 (relative PBH threshold), got -1e-10"),
    case("controllability-tol-bool", lambda: controllability(A0, B0, tol=True),
         "tol must be a number >= 0 (relative PBH threshold), got True"),
    case("controllability-tol-string", lambda: controllability(A0, B0, tol="1e-10"),
         "tol must be a number >= 0 (relative PBH threshold), got '1e-10'"),
    case("controllability-tol-nan", lambda: controllability(A0, B0, tol=math.nan),
         "tol must be a number >= 0 (relative PBH threshold), got nan"),
    case("place-input-names-count", lambda: place(A0, B0, [-1, -2], input_names=["delta_c", "delta_f"]),
         "input_names must name the 1 inputs (columns of B), got 2 names"),
    case("place-zero-column", lambda: place(A0, [[0.0, 0.0], [1.0, 0.0]], [-1, -2]),
         "input 1 has no effect on the model (its column of B is zero): the system is not controllable by "
         "input 1"),
    case("place-zero-column-named",
         lambda: place(A0, [[0.0, 0.0], [1.0, 0.0]], [-1, -2], input_names=["delta_c", "delta_f"]),
         "delta_f has no effect on the model (its column of B is zero): the system is not controllable by "
         "delta_f"),
    case("place-column-at-rounding-level", lambda: place(A0, [[1.0, 1e-20], [0.0, 0.0]], [-1, -2]),
         "input 1 has no effect on the model (its column of B is zero at the rounding level of B, norm "
         "1e-20): the system is not controllable by input 1"),
    case("place-state-names-count", lambda: place(A0, B0, [-1, -2], state_names=["w", "q", "theta"]),
         "state_names must name the 2 states (rows of A), got 3 names"),
    case("place-option-passed-on", lambda: place(A0, B0, [-1, -2], method="lqr"),
         "place: method must be one of ('auto', 'robust', 'knv', 'normal', 'schur'), got 'lqr'"),
    case("normal-form-poles-size", lambda: normal_form_poles(A0, B0, [[1.0, 2.0]]),
         "normal_form_poles needs n = m = 2"),
    case("normal-form-poles-k-nan", lambda: normal_form_poles(A0, np.eye(2), [[1.0, math.nan], [0.0, 1.0]]),
         "K contains NaN or inf"),
    case("normal-form-poles-k-vector", lambda: normal_form_poles(A0, np.eye(2), [1.0, 2.0]),
         "K must be 2-dimensional, got shape (2,)"),
    case("lqr-q-shape", lambda: lqr(A0, B0, np.eye(3)),
         "Q must be 2x2 and R 1x1, got (3, 3) and (1, 1)"),
    case("lqr-r-shape", lambda: lqr(A0, B0, None, np.eye(2)),
         "Q must be 2x2 and R 1x1, got (2, 2) and (2, 2)"),
    case("lqr-q-indefinite", lambda: lqr(A0, B0, [[1.0, 0.0], [0.0, -1.0]]),
         "Q must be symmetric positive semidefinite"),
    case("lqr-q-asymmetric", lambda: lqr(A0, B0, [[1.0, 0.5], [0.0, 1.0]]),
         "Q must be symmetric positive semidefinite"),
    case("lqr-r-zero", lambda: lqr(A0, B0, None, [[0.0]]),
         "R must be symmetric positive definite"),
    case("lqr-r-negative", lambda: lqr(A0, B0, None, [[-1.0]]),
         "R must be symmetric positive definite"),
    case("lqr-q-nan", lambda: lqr(A0, B0, [[1.0, 0.0], [0.0, math.nan]]),
         "Q contains NaN or inf"),
    case("lqr-uncontrollable", lambda: lqr(A_UNC, B_UNC),
         "uncontrollable mode(s) at 2+0j: no LQR gain stabilises them"),
    case("lqr-uncontrollable-pair", lambda: lqr([[1.0, 0, 0], [0, 0, 3.0], [0, -3.0, 0]], [[1.0], [0], [0]]),
         "uncontrollable mode(s) at 0+3j, 0-3j: no LQR gain stabilises them"),
    case("loop-margins-k-shape", lambda: loop_margins(A0, B0, [[1.0, 2.0], [3.0, 4.0]]),
         "K must be 1x2, got (2, 2)"),
    case("loop-margins-unstable", lambda: loop_margins(A0, B0, [[-1.0, -1.0]]),
         "the nominal closed loop is unstable: margins are undefined"),
    case("loop-margins-k-nan", lambda: loop_margins(A0, B0, [[1.0, math.nan]]),
         "K contains NaN or inf"),
]

ENGINE = [
    case("method-unknown", lambda: engine_place(A0, B0, [-1, -2], method="lqr"),
         "place: method must be one of ('auto', 'robust', 'knv', 'normal', 'schur'), got 'lqr'"),
    case("maxiter-zero", lambda: engine_place(A0, B0, [-1, -2], maxiter=0),
         "place: maxiter must be an integer >= 1, got 0"),
    case("maxiter-float", lambda: engine_place(A0, B0, [-1, -2], maxiter=100.0),
         "place: maxiter must be an integer >= 1, got 100.0"),
    case("rtol-zero", lambda: engine_place(A0, B0, [-1, -2], rtol=0.0),
         "place: rtol must be a number in (0, 1) (relative change that stops an iteration), got 0.0"),
    case("rtol-one", lambda: engine_place(A0, B0, [-1, -2], rtol=1),
         "place: rtol must be a number in (0, 1) (relative change that stops an iteration), got 1"),
    case("rtol-string", lambda: engine_place(A0, B0, [-1, -2], rtol="1e-6"),
         "place: rtol must be a number in (0, 1) (relative change that stops an iteration), got '1e-6'"),
    case("sweeps-negative", lambda: engine_place(A0, B0, [-1, -2], sweeps=-1),
         "place: sweeps must be an integer >= 0, got -1"),
    case("starts-zero", lambda: engine_place(A0, B0, [-1, -2], starts=0),
         "place: starts must be None or an integer >= 1, got 0"),
    case("starts-bool", lambda: engine_place(A0, B0, [-1, -2], starts=True),
         "place: starts must be None or an integer >= 1, got True"),
    case("uncontrollable-option", lambda: engine_place(A0, B0, [-1, -2], uncontrollable="ignore"),
         "place: uncontrollable must be one of ('error', 'keep'), got 'ignore'"),
    case("pole-tol-zero", lambda: engine_place(A0, B0, [-1, -2], pole_tol=0.0),
         "place: pole_tol must be a number > 0 (inf: no accuracy warning), got 0.0"),
    case("pole-tol-nan", lambda: engine_place(A0, B0, [-1, -2], pole_tol=math.nan),
         "place: pole_tol must be a number > 0 (inf: no accuracy warning), got nan"),
    case("a-not-square", lambda: engine_place([[0, 1, 0], [0, 0, 1]], B0, [-1, -2]),
         "A must be a non-empty square matrix, got shape (2, 3)"),
    case("a-empty", lambda: engine_place(np.zeros((0, 0)), np.zeros((0, 1)), []),
         "A must be a non-empty square matrix, got shape (0, 0)"),
    case("b-rows", lambda: engine_place(A0, [[1.0], [0.0], [0.0]], [-1, -2]),
         "B must have 2 rows like A (shape (n, m)), got shape (3, 1)"),
    case("b-no-columns", lambda: engine_place(A0, np.zeros((2, 0)), [-1, -2]),
         "B must have 2 rows like A (shape (n, m)), got shape (2, 0)"),
    case("a-nan", lambda: engine_place([[0, math.nan], [0, 0]], B0, [-1, -2]),
         "A contains NaN or inf"),
    case("b-inf", lambda: engine_place(A0, [[0.0], [math.inf]], [-1, -2]),
         "B contains NaN or inf"),
    case("b-complex", lambda: engine_place(A0, [[0.0], [1 + 0.5j]], [-1, -2]),
         "B must be real: it has imaginary parts up to 0.5 (state feedback for complex systems is not "
         "supported)"),
    case("poles-strings", lambda: engine_place(A0, B0, ["fast", "slow"]),
         "poles must be numbers, got ['fast', 'slow']"),
    case("poles-2d", lambda: engine_place(A0, B0, [[-1, -2]]),
         "poles must be a 1-D sequence, got shape (1, 2)"),
    case("poles-nan", lambda: engine_place(A0, B0, [-1, math.nan]),
         "poles contain NaN or inf"),
    case("b-zero", lambda: engine_place(A0, [[0.0], [0.0]], [-1, -2]),
         "B is zero: no input reaches any state, so no pole can be moved"),
    case("pole-count", lambda: engine_place(A0, B0, [-1, -2, -3]),
         "need 2 poles for a 2-state system, got 3"),
    case("poles-not-conjugate", lambda: engine_place(A0, B0, [-1 + 2j, -1 - 3j]),
         "poles must come in conjugate pairs: -1+2j has no conjugate in the list"),
    case("pole-without-partner", lambda: engine_place(A0, B0, [-1 + 2j, -2]),
         "poles must come in conjugate pairs: -1+2j has no conjugate in the list"),
    case("uncontrollable-mode", lambda: engine_place(A_UNC, B_UNC, [-1, -2]),
         "uncontrollable mode(s) at 2: no state feedback can move them (controllable subspace has "
         "dimension 1 of 2)"),
    case("repeated-pole-robust", lambda: engine_place(A0, B0, [-1, -1], method="robust"),
         "pole -1 is repeated 2 times, more than rank(B) = 1: no diagonalisable closed loop exists; use "
         "method='schur' (or 'auto')"),
    case("repeated-pole-knv",
         lambda: engine_place([[0, 1, 0], [0, 0, 1], [0, 0, 0]], [[0, 0], [1, 0], [0, 1]], [-1, -1, -1],
                              method="knv"),
         "pole -1 is repeated 3 times, more than rank(B) = 2: no diagonalisable closed loop exists; use "
         "method='schur' (or 'auto')"),
    case("normal-needs-full-rank", lambda: engine_place(A0, B0, [-1, -2], method="normal"),
         "method='normal' needs rank(B) = n = 2, got rank 1"),
    case("keep-pole-count", lambda: engine_place(A_KEEP, B_KEEP, [-1], uncontrollable="keep"),
         "need 3 poles (the kept uncontrollable modes among them) or the 2 poles of the controllable part, "
         "got 1"),
    case("keep-mode-not-requested", lambda: engine_place(A_KEEP, B_KEEP, [-1, -2, -3], uncontrollable="keep"),
         "uncontrollable mode 5 is not among the requested poles: with uncontrollable='keep' request the "
         "modes (5) among the 3 poles, or only the 2 poles of the controllable part"),
    case("keep-controllable-part-not-conjugate",
         lambda: engine_place(A_KEEP, B_KEEP, [-1 + 1j, -2], uncontrollable="keep"),
         "poles must come in conjugate pairs: -1+1j has no conjugate in the list (controllable part)"),
    case("gain-out-of-range", lambda: engine_place([[1e200]], [[1e-200]], [-1e200]),
         "place: the gain is out of floating-point range (|K| about 1e400; A and the poles are of order "
         "7.65e+199, B of order 1.31e-200)"),
    case("gain-underflow", lambda: engine_place(A_FULL * 1e-300, B_FULL * 1e300, [-1e-300, -3e-300]),
         "place: the gain is out of floating-point range (|K| about 1e-599; A and the poles are of order "
         "2.99e-300, B of order 1.34e+300)"),
    case("batch-gain-underflow",
         lambda: place_batch(np.array([A_FULL, A_FULL * 1e-300]), np.array([B_FULL, B_FULL * 1e300]),
                             [[-1.0, -3.0], [-1e-300, -3e-300]]),
         "system 1: place_batch: the gain is out of floating-point range (A and the poles are of order "
         "2.99e-300, B of order 1.34e+300)"),
    case("batch-gain-overflow",
         lambda: place_batch(np.array([A0, np.array(A0) * 1e200]), np.array([B0, np.array(B0) * 1e-200]),
                             [[-1.0, -2.0], [-1e200, -2e200]]),
         "system 1: place: the gain is out of floating-point range (|K| about 1e400; A and the poles are of "
         "order 1.53e+200, B of order 1.31e-200)"),
    case("batch-method", lambda: place_batch([A0], [B0], [[-1, -2]], method="schur"),
         "place_batch: method must be one of ('auto', 'robust', 'knv'), got 'schur'"),
    case("batch-maxiter", lambda: place_batch([A0], [B0], [[-1, -2]], maxiter=-5),
         "place_batch: maxiter must be an integer >= 1, got -5"),
    case("batch-poles-strings", lambda: place_batch([A0], [B0], [["a", "b"]]),
         "poles must be a numeric array: complex() arg is a malformed string"),
    case("batch-a-2d", lambda: place_batch(A0, [B0], [[-1, -2]]),
         "A must have shape (N, n, n), got (2, 2)"),
    case("batch-b-rows", lambda: place_batch([A0], [[[1.0], [0.0], [0.0]]], [[-1, -2]]),
         "B must have shape (1, 2, m) like A, got (1, 3, 1)"),
    case("batch-b-2d", lambda: place_batch([A0], B0, [[-1, -2]]),
         "B must have shape (1, 2, m) like A, got (2, 1)"),
    case("batch-poles-shape", lambda: place_batch([A0], [B0], [[-1, -2, -3]]),
         "poles must have shape (1, 2), got (1, 3)"),
    case("batch-a-nan", lambda: place_batch([A0, [[0, math.nan], [0, 0]]], [B0, B0], [[-1, -2]] * 2),
         "A of system 1 contains NaN or inf"),
    case("batch-b-nan", lambda: place_batch([A0, A0], [B0, [[math.nan], [1.0]]], [[-1, -2]] * 2),
         "B of system 1 contains NaN or inf"),
    case("batch-b-zero", lambda: place_batch([A0, A0], [B0, [[0.0], [0.0]]], [[-1, -2]] * 2),
         "system 1: B is zero: no input reaches any state, so no pole can be moved"),
    case("batch-not-conjugate", lambda: place_batch([A0, A0], [B0, B0], [[-1, -2], [-1 + 1j, -2]]),
         "poles must come in conjugate pairs: -1+1j has no conjugate in the list (system 1)"),
    case("batch-uncontrollable", lambda: place_batch([A0, A_UNC], [B0, B_UNC], [[-1, -2]] * 2),
         "system 1: uncontrollable mode(s) at 2: no state feedback can move them (controllable subspace "
         "has dimension 1 of 2)"),
    case("batch-b-complex", lambda: place_batch([A0], [[[0.0], [1j]]], [[-1, -2]]),
         "B must be real: it has imaginary parts up to 1 (state feedback for complex systems is not "
         "supported)"),
    case("robustness-not-square", lambda: robustness([[1.0, 2.0]]),
         "A_cl must be a non-empty square matrix, got shape (1, 2)"),
    case("robustness-empty", lambda: robustness(np.zeros((0, 0))),
         "A_cl must be a non-empty square matrix, got shape (0, 0)"),
    case("robustness-nan", lambda: robustness([[math.nan, 0.0], [0.0, 1.0]]),
         "A_cl contains NaN or inf"),
    case("robustness-complex", lambda: robustness([[1j, 0.0], [0.0, 1.0]]),
         "A_cl must be real: it has imaginary parts up to 1 (state feedback for complex systems is not "
         "supported)"),
]


@pytest.mark.parametrize("call, exc, message", CORE + ENGINE)
def test_core_and_placement(call, exc, message):
    check_refusal(call, exc, message)


# -- design, schedule, analysis --------------------------------------------------------------------------

@functools.cache
def paper_lm():
    """The paper preset's full linear model (five states), trimmed."""
    return linearize(trim(PitchModel(*preset("paper"))))


@functools.cache
def dk_lm():
    """The benchmark's linear model (four states, constant speed)."""
    return linearize(trim(PitchModel(*preset("dk2003"))))


@functools.cache
def nominal():
    """The LQR design on the paper's (w, q): the nominal controller of a schedule."""
    return design_controller(paper_lm(), DesignSpec(controller="lqr"))


#: A two-speed schedule on (w, q) with zero gains.
SCHEDULE = GainSchedule((120.0, 130.0), (0.02,), ("w", "q"), np.zeros((2, 1, 2, 2)))
BATCH_LM = LinearModel(np.zeros((3, 2, 2)), np.zeros((3, 2, 2)), ("w", "q"), ("delta_c", "delta_f"))
GAIN = [[1.0, 2.0], [3.0, 4.0]]


def gains(**data):
    """``controller_from_data`` of the file ``k.toml`` on the paper model."""
    return lambda: controller_from_data(data, paper_lm(), "k.toml")


def schedule_data(**changes):
    data = {"speeds": [120.0], "sigmas": [0.02], "feedback_states": ["w", "q"],
            "gains": np.zeros((1, 1, 2, 2)).tolist()}
    data.update(changes)
    return {k: v for k, v in data.items() if v is not None}


DESIGN = [
    case("spec-controller-unknown", lambda: DesignSpec(controller="pid"),
         "controller must be one of place, lqr, gain, none, schedule, got 'pid'"),
    case("spec-poles-pairs", lambda: DesignSpec(poles=((-1, 0), (-2, 0))),
         "[design] poles must be a list of finite [re, im] pairs [rad/s]"),
    case("spec-poles-nan", lambda: DesignSpec(poles=(-1.0, math.nan)),
         "[design] poles must be a list of finite [re, im] pairs [rad/s]"),
    case("spec-natural-frequency-negative", lambda: DesignSpec(natural_frequency=-100.0),
         "[design] natural_frequency must be > 0 [rad/s], got -100.0"),
    case("spec-natural-frequency-inf", lambda: DesignSpec(natural_frequency=math.inf),
         "[design] natural_frequency must be > 0 [rad/s], got inf"),
    case("spec-damping-zero", lambda: DesignSpec(damping=0.0),
         "[design] damping must be > 0 [-], got 0.0"),
    case("spec-damping-nan", lambda: DesignSpec(damping=math.nan),
         "[design] damping must be > 0 [-], got nan"),
    case("spec-gain-nan", lambda: DesignSpec(controller="gain", gain=((1.0, math.nan), (0.0, 1.0))),
         "[design] gain contains NaN or inf"),
    case("spec-lqr-q-inf", lambda: DesignSpec(lqr_q=(1.0, math.inf)),
         "[design] lqr_q contains NaN or inf"),
    case("spec-lqr-r-nan", lambda: DesignSpec(lqr_r=(math.nan, 1.0)),
         "[design] lqr_r contains NaN or inf"),
    case("spec-gain-missing", lambda: DesignSpec(controller="gain"),
         "controller 'gain' needs [design] gain = [[...], [...]] (rad per state unit)"),
    case("spec-schedule-missing", lambda: DesignSpec(controller="schedule"),
         "controller 'schedule' needs a gain schedule file: [simulation] schedule = "
         '"path/to/schedule.toml" or --schedule FILE (a file written by supercav schedule)'),
    case("controller-k-shape",
         lambda: Controller("gain", np.zeros((1, 2)), ("w", "q"), ("delta_c", "delta_f"), ("w", "q")),
         "Controller.K must have the shape (inputs, states) = (2, 2), got (1, 2)"),
    case("controller-k-nan",
         lambda: Controller("gain", np.array([[0.0, np.nan], [1.0, 2.0]]), ("w", "q"), ("delta_c", "delta_f"),
                            ("w", "q")),
         "Controller.K must be finite, got [[0.0, nan], [1.0, 2.0]]"),
    case("controller-feedback-states",
         lambda: Controller("gain", np.zeros((2, 2)), ("w", "q"), ("delta_c", "delta_f"), ("w", "theta")),
         "feedback states ['theta'] are not states of the model ('w', 'q')"),
    case("design-batch", lambda: design_controller(BATCH_LM, DesignSpec()),
         "design_controller needs one linear model, not a batch"),
    case("design-schedule-not-read",
         lambda: design_controller(paper_lm(), DesignSpec(controller="schedule", schedule="gains.toml")),
         "controller 'schedule' needs the gain schedule 'gains.toml' read "
         "(supercav.io.config.load_schedule)"),
    case("design-schedule-feedback-states",
         lambda: design_controller(paper_lm(), DesignSpec(controller="schedule", schedule="gains.toml",
                                                          feedback_states=("w", "q", "theta")),
                                   schedule=SCHEDULE),
         "[design] feedback_states ('w', 'q', 'theta') differ from those of the gain schedule ('w', 'q')"),
    case("design-feedback-unknown",
         lambda: design_controller(paper_lm(), DesignSpec(feedback_states=("w", "alpha"))),
         "feedback states ['alpha'] are not states of the model ('u', 'w', 'q', 'theta', 'z')"),
    case("design-feedback-speed-at-constant-speed",
         lambda: design_controller(dk_lm(), DesignSpec(feedback_states=("u", "w"))),
         "feedback states ['u'] are not states of the model ('z', 'theta', 'w', 'q')"),
    case("design-gain-shape",
         lambda: design_controller(paper_lm(), DesignSpec(controller="gain",
                                                          gain=((1.0, 2.0, 3.0), (4.0, 5.0, 6.0)))),
         "[design] gain must be 2x2 over the feedback states ('w', 'q'), got (2, 3)"),
    case("design-lqr-q-length", lambda: design_controller(paper_lm(), DesignSpec(lqr_q=(1.0, 2.0, 3.0))),
         "[design] lqr_q needs 2 entries (one per feedback state w, q) and lqr_r 2 (one per input), got 3 "
         "in lqr_q"),
    case("design-lqr-r-length", lambda: design_controller(paper_lm(), DesignSpec(lqr_r=(1.0,))),
         "[design] lqr_q needs 2 entries (one per feedback state w, q) and lqr_r 2 (one per input), got 1 "
         "in lqr_r"),
    case("design-pole-count",
         lambda: design_controller(paper_lm(), DesignSpec(controller="place",
                                                          poles=(-1000.0, -2000.0, -3000.0))),
         "[design] poles: 3 given for 2 feedback states ('w', 'q')"),
    case("design-pole-count-argument",
         lambda: design_controller(paper_lm(), DesignSpec(controller="place"), poles=[-1000.0]),
         "[design] poles: 1 given for 2 feedback states ('w', 'q')"),
    case("file-no-gain", gains(feedback_states=["w", "q"]),
         "controller file 'k.toml' needs gain = [[...], ...] and feedback_states = [...] (or a gain "
         "schedule: speeds, sigmas, gains)"),
    case("file-no-feedback-states", gains(gain=GAIN),
         "controller file 'k.toml': feedback_states must be a list of state names"),
    case("file-feedback-states-string", gains(gain=GAIN, feedback_states="w, q"),
         "controller file 'k.toml': feedback_states must be a list of state names"),
    case("file-gain-strings", gains(gain=[["1", "x"], [3.0, 4.0]], feedback_states=["w", "q"]),
         "controller file 'k.toml': gain must be a matrix of numbers"),
    case("file-gain-ragged", gains(gain=[[1.0, 2.0], [3.0]], feedback_states=["w", "q"]),
         "controller file 'k.toml': gain must be a matrix of numbers"),
    case("file-gain-shape", gains(gain=[[1.0, 2.0, 3.0], [3.0, 4.0, 5.0]], feedback_states=["w", "q"]),
         "controller file 'k.toml': gain must be 2x2 numbers (inputs x feedback states), got shape "
         "(2, 3)"),
    case("file-gain-inf", gains(gain=[[1.0, 2.0], [3.0, float("inf")]], feedback_states=["w", "q"]),
         "controller file 'k.toml': gain must be finite, got [[1.0, 2.0], [3.0, inf]]"),
    case("file-feedback-unknown", gains(gain=GAIN, feedback_states=["w", "alpha"]),
         "controller file 'k.toml': feedback states ['alpha'] are not states of the model ('u', 'w', 'q', "
         "'theta', 'z')"),
    case("file-schedule-missing-key",
         lambda: controller_from_data({"speeds": [120.0], "gains": []}, paper_lm(), "s.toml"),
         "s.toml: a gain schedule needs speeds, sigmas, feedback_states and gains (missing 'sigmas')"),
    case("file-schedule-feedback-unknown",
         lambda: controller_from_data(schedule_data(feedback_states=["w", "alpha"]), paper_lm(), "s.toml"),
         "controller file 's.toml': feedback states ['alpha'] are not states of the model ('u', 'w', 'q', "
         "'theta', 'z')"),
    case("schedule-gains-shape",
         lambda: GainSchedule((120.0, 130.0), (0.02,), ("w", "q"), np.zeros((2, 2, 2))),
         "gain schedule: gains must have the shape (2, 1, 2, 2) (speeds x sigmas x inputs x feedback "
         "states), got (2, 2, 2)"),
    case("schedule-gains-nan",
         lambda: GainSchedule((120.0, 130.0), (0.02,), ("w", "q"),
                              np.where(np.arange(8).reshape(2, 1, 2, 2) == 5, np.nan, 0.0)),
         "gain schedule: gains must be finite, got nan at index (1, 0, 0, 1) (speed, sigma, input, feedback "
         "state)"),
    case("schedule-speeds-decreasing",
         lambda: GainSchedule((130.0, 120.0), (0.02,), ("w", "q"), np.zeros((2, 1, 2, 2))),
         "gain schedule: speeds must be a non-empty increasing list"),
    case("schedule-speeds-repeated",
         lambda: GainSchedule((120.0, 120.0), (0.02,), ("w", "q"), np.zeros((2, 1, 2, 2))),
         "gain schedule: speeds must be a non-empty increasing list"),
    case("schedule-sigmas-empty", lambda: GainSchedule((120.0,), (), ("w", "q"), np.zeros((1, 0, 2, 2))),
         "gain schedule: sigmas must be a non-empty increasing list"),
    case("schedule-data-missing-gains", lambda: schedule_from_data(schedule_data(gains=None), "s.toml"),
         "s.toml: a gain schedule needs speeds, sigmas, feedback_states and gains (missing 'gains')"),
    case("schedule-data-decreasing",
         lambda: schedule_from_data(schedule_data(speeds=[130.0, 120.0],
                                                  gains=np.zeros((2, 1, 2, 2)).tolist()), "s.toml"),
         "s.toml: gain schedule: speeds must be a non-empty increasing list"),
    case("operating-point-nan-in-an-array",  # the number as Python writes it, not numpy's np.float64(nan)
         lambda: OperatingPoint(speed=np.array([124.0, np.nan]), sigma=0.02),
         "OperatingPoint.speed must be finite [m/s], got nan (sample index 1 of 2, from 0)"),
    case("grid-speed-zero", lambda: linear_grid(*preset("paper"), [120.0, 0.0], [0.02, 0.02], ("w", "q")),
         "OperatingPoint.speed must be > 0 [m/s], got 0.0 (sample index 1 of 2, from 0)"),
    case("grid-short-cavity",
         lambda: linear_grid(*preset("paper"), [120.0, 124.0, 124.0], [0.02, 0.2, 0.3], ("w", "q")),
         "2 grid point(s) cannot be analysed, e.g. speed 124 m/s, sigma 0.2: the cavity (length 0.4197 m "
         "at sigma = 0.2) is shorter than the body behind the cavitator (1.8 m): lower sigma; this model "
         "needs the body inside its cavity"),
    case("grid-no-trim", lambda: linear_grid(*preset("paper"), [124.0, 10.0], [0.02, 0.02], ("w", "q")),
         "no trim at speed 10 m/s, sigma 0.02: no trim within +-45 deg of deflection: the iteration "
         "reached delta = [6.22, 123.34] deg; the surfaces cannot carry the weight 58.28 N at 10 m/s"),
    case("build-schedule-controller",
         lambda: build_schedule(*preset("paper"), nominal(), [120.0, 130.0], [0.02], controller="pid"),
         "schedule --controller must be 'place' or 'lqr', got 'pid'"),
    case("build-schedule-pole-count",
         lambda: build_schedule(*preset("paper"), nominal(), [120.0, 130.0], [0.02], poles=[-1000.0]),
         "schedule: 1 poles requested for 2 feedback states ('w', 'q')"),
    case("build-schedule-lqr-weights",
         lambda: build_schedule(*preset("paper"), nominal(), [120.0, 130.0], [0.02], controller="lqr",
                                Q=np.eye(3)),
         "schedule: LQR weights must be 2x2 (Q) and 2x2 (R)"),
    case("scheduled-feedback-states",
         lambda: ScheduledStateFeedback(SCHEDULE, np.zeros(4), np.zeros(2), ("z", "theta", "q", "u"),
                                        124.0, 0.02),
         "gain schedule: feedback states ['w'] are not states of the model ('z', 'theta', 'q', 'u')"),
    case("sampled-delay", lambda: sampled_closed_loop(A0, B0, [[1.0, 1.0]], 0.01, delay_samples=2),
         "delay_samples must be 0 or 1, got 2"),
    case("sampled-period-zero", lambda: sampled_closed_loop(A0, B0, [[1.0, 1.0]], 0.0),
         "sample period must be > 0 [s], got 0.0"),
    case("sampled-period-nan", lambda: sampled_closed_loop(A0, B0, [[1.0, 1.0]], math.nan),
         "sample period must be > 0 [s], got nan"),
    case("sampled-period-negative", lambda: sampled_closed_loop(A0, B0, [[1.0, 1.0]], -1e-3),
         "sample period must be > 0 [s], got -0.001"),
    case("period-limit-unstable", lambda: sampled_period_limit(A0, B0, [[-1.0, 1.0]]),
         "the continuous closed loop A - B K is not stable: no sample period keeps it stable"),
    case("period-limit-marginal", lambda: sampled_period_limit(A0, B0, [[0.0, 0.0]]),
         "the continuous closed loop A - B K is not stable: no sample period keeps it stable"),
    case("steps-unstable", lambda: closed_loop_steps(LinearModel(A0, B0, ("z", "w"), ("delta",)), [[-1.0, 1.0]]),
         "closed loop is not asymptotically stable (poles [ 0.61803399 -1.61803399]); no step metrics"),
    case("frozen-time-duration-zero", lambda: frozen_time_stability(np.array([[[-1.0]]]), 0.0, ("w",)),
         "frozen_time_stability: duration must be > 0 [s], got 0.0"),
    case("frozen-time-duration-nan", lambda: frozen_time_stability(np.array([[[-1.0]]]), math.nan, ("w",)),
         "frozen_time_stability: duration must be > 0 [s], got nan"),
]


@pytest.mark.parametrize("call, exc, message", DESIGN)
def test_design_schedule_analysis(call, exc, message):
    check_refusal(call, exc, message)


# -- the model: vehicle, hydro, eom, trimming, linearization -------------------------------------------

@functools.cache
def paper():
    return preset("paper")


@functools.cache
def dk():
    return preset("dk2003")


@functools.cache
def paper_model():
    return PitchModel(*paper())


def with_memory(vehicle):
    return replace(vehicle, components=replace(vehicle.components, cavity_memory=True))


BODY = Body(0.05808, 1.8)
CAVITATOR = Cavitator(0.0191)
FINS = Fins(chord=0.02, span=0.074, distance=1.2)
MASS = MassProperties(5.94, 0.524, 1.093)


def vehicle(**changes):
    parts = dict(cavitator=CAVITATOR, body=BODY, fins=FINS, mass=MASS)
    parts.update(changes)
    return lambda: Vehicle(**parts)


def op_with(**changes):
    return replace(paper()[1], **changes)


MODEL = [
    case("water-density-negative", lambda: Water(density=-1000.0),
         "Water.density must be > 0 [kg/m^3], got -1000.0"),
    case("water-gravity-nan", lambda: Water(gravity=math.nan),
         "Water.gravity must be finite [m/s^2], got nan"),
    case("water-density-string", lambda: Water(density="1000"),
         "Water.density must be a real number [kg/m^3], got '1000'"),
    case("water-density-bool-array", lambda: Water(density=np.array([True])),
         "Water.density must be real numbers [kg/m^3], got an array of bool"),
    case("op-speed-zero", lambda: OperatingPoint(0.0, 0.02),
         "OperatingPoint.speed must be > 0 [m/s], got 0.0"),
    case("op-sigma-negative", lambda: OperatingPoint(124.0, -0.02),
         "OperatingPoint.sigma must be > 0 [-], got -0.02"),
    case("op-speed-bool", lambda: OperatingPoint(True, 0.02),
         "OperatingPoint.speed must be a real number [m/s], got True"),
    case("op-speed-none", lambda: OperatingPoint(None, 0.02),
         "OperatingPoint.speed must be a real number [m/s], got None"),
    case("op-sigma-inf", lambda: OperatingPoint(124.0, math.inf),
         "OperatingPoint.sigma must be finite [-], got inf"),
    case("op-speed-batch", lambda: OperatingPoint(np.array([124.0, 120.0, -1.0]), 0.02),
         "OperatingPoint.speed must be > 0 [m/s], got -1.0 (sample index 2 of 3, from 0)"),
    case("cavitator-radius-zero", lambda: Cavitator(0.0),
         "Cavitator.radius must be > 0 [m], got 0.0"),
    case("cavitator-station-negative", lambda: Cavitator(0.0191, station=-0.1),
         "Cavitator.station must be >= 0 [m], got -0.1"),
    case("cavitator-drag-negative", lambda: Cavitator(0.0191, drag_coefficient=-0.82),
         "Cavitator.drag_coefficient must be > 0 [-], got -0.82"),
    case("body-radius-negative", lambda: Body(-0.05, 1.8),
         "Body.radius must be > 0 [m], got -0.05"),
    case("body-length-zero", lambda: Body(0.05, 0.0),
         "Body.length must be > 0 [m], got 0.0"),
    case("fins-distance-missing", lambda: Fins(chord=0.02, span=0.07),
         "Fins.distance is required [m aft of the cavitator]"),
    case("fins-chord-negative", lambda: Fins(chord=-0.02, span=0.07, distance=1.2),
         "Fins.chord must be > 0 [m], got -0.02"),
    case("fins-span-zero", lambda: Fins(chord=0.02, span=0.0, distance=1.2),
         "Fins.span must be > 0 [m], got 0.0"),
    case("fins-distance-negative", lambda: Fins(chord=0.02, span=0.07, distance=-1.2),
         "Fins.distance must be > 0 [m], got -1.2"),
    case("fins-effectiveness-zero", lambda: Fins(distance=1.8, effectiveness=0.0),
         "Fins.effectiveness must be > 0 [-], got 0.0"),
    case("fins-count-zero", lambda: Fins(chord=0.02, span=0.07, distance=1.2, count=0),
         "Fins.count must be an integer >= 1, got 0"),
    case("fins-count-float", lambda: Fins(chord=0.02, span=0.07, distance=1.2, count=2.0),
         "Fins.count must be an integer >= 1, got 2.0"),
    case("fins-count-bool", lambda: Fins(chord=0.02, span=0.07, distance=1.2, count=True),
         "Fins.count must be an integer >= 1, got True"),
    case("components-cavitator", lambda: Components(cavitator="disk"),
         "Components.cavitator must be one of paper, linear, linear-v2; got 'disk'"),
    case("components-fins", lambda: Components(fins="flat"),
         "Components.fins must be one of paper, benchmark; got 'flat'"),
    case("components-planing", lambda: Components(planing="paper"),
         "Components.planing must be one of none, benchmark; got 'paper'"),
    case("components-speed", lambda: Components(speed="variable"),
         "Components.speed must be one of dynamic, constant; got 'variable'"),
    case("components-kinematics", lambda: Components(kinematics="linear"),
         "Components.kinematics must be one of exact, small-angle; got 'linear'"),
    case("components-reference", lambda: Components(reference="nose"),
         "Components.reference must be one of cg, cavitator; got 'nose'"),
    case("components-memory-string", lambda: Components(cavity_memory="yes"),
         "Components.cavity_memory must be true or false, got 'yes'"),
    case("components-memory-integer", lambda: Components(cavity_memory=1),
         "Components.cavity_memory must be true or false, got 1"),
    case("components-memory-without-planing", lambda: Components(cavity_memory=True),
         "Components.cavity_memory needs a planing model (it only changes the planing force)"),
    case("mass-zero", lambda: MassProperties(0.0, 0.5, 1.1),
         "MassProperties.mass must be > 0 [kg], got 0.0"),
    case("pitch-inertia-negative", lambda: MassProperties(6.0, -0.5, 1.1),
         "MassProperties.pitch_inertia must be > 0 [kg m^2], got -0.5"),
    case("cg-station-inf", lambda: MassProperties(6.0, 0.5, math.inf),
         "MassProperties.cg_station must be finite [m], got inf"),
    case("density-ratio-zero", lambda: MassProperties.from_geometry(BODY, 0.0),
         "MassProperties.density_ratio must be > 0 [-], got 0.0"),
    case("density-ratio-nan", lambda: MassProperties.from_geometry(BODY, math.nan),
         "MassProperties.density_ratio must be finite [-], got nan"),
    case("vehicle-body-tuple", vehicle(body=(0.05808, 1.8)),
         "Vehicle.body must be a Body", TypeError),
    case("vehicle-cavity-string", vehicle(cavity="benchmark"),
         "Vehicle.cavity must be a CavityModel or BenchmarkCavity", TypeError),
    case("vehicle-water-number", vehicle(water=1000.0),
         "Vehicle.water must be a Water", TypeError),
    case("vehicle-reading-string", vehicle(fin_reading="paper"),
         "Vehicle.fin_reading must be a SurfaceReading", TypeError),
    case("vehicle-paper-fins-without-chord", vehicle(fins=Fins(distance=1.2, effectiveness=0.5)),
         "the 'paper' fin model needs Fins.chord and Fins.span [m]"),
    case("vehicle-benchmark-fins-without-effectiveness", vehicle(components=Components(fins="benchmark")),
         "the 'benchmark' fin model needs Fins.effectiveness (n, e.g. 0.5)"),
    case("vehicle-cavitator-too-large", vehicle(cavitator=Cavitator(0.06)),
         "cavitator radius Rn = 0.06 m must be smaller than the body radius R = 0.05808 m"),
    case("vehicle-cavitator-behind-tail", vehicle(cavitator=Cavitator(0.0191, station=2.0)),
         "Cavitator.station = 2.0 m lies beyond the body length 1.8 m"),
    case("vehicle-fins-behind-tail", vehicle(fins=replace(FINS, distance=2.0)),
         "fins at 2.0 m aft of the nose (Fins.distance = 2.0 m) lie beyond the body length 1.8 m"),
    case("vehicle-cg-behind-tail", vehicle(mass=replace(MASS, cg_station=1.9)),
         "MassProperties.cg_station = 1.9 m must lie between the cavitator (0.0 m) and the tail (1.8 m)"),
    case("vehicle-cg-ahead-of-cavitator",
         vehicle(cavitator=Cavitator(0.0191, station=0.2), mass=replace(MASS, cg_station=0.1)),
         "MassProperties.cg_station = 0.1 m must lie between the cavitator (0.2 m) and the tail (1.8 m)"),
    case("vehicle-batch", vehicle(cavitator=Cavitator(np.array([0.0191, 0.07]))),
         "cavitator radius Rn = 0.07 m must be smaller than the body radius R = 0.05808 m (sample index 1 of 2, from 0)"),
    case("preset-unknown", lambda: preset("cao2011"),
         "unknown preset 'cao2011'; available: dk2003, paper"),
    case("cavity-coefficient-zero", lambda: CavityModel(rc_a=0.0),
         "CavityModel.rc_a must be > 0 [-], got 0.0"),
    case("cavity-x1-negative", lambda: CavityModel(x1_over_rn=-2.0),
         "CavityModel.x1_over_rn must be > 0 [-], got -2.0"),
    case("benchmark-exponent-negative", lambda: BenchmarkCavity(exponent=-1.0),
         "BenchmarkCavity.exponent must be > 0 [-], got -1.0"),
    case("benchmark-neck-nan", lambda: BenchmarkCavity(neck_c=math.nan),
         "BenchmarkCavity.neck_c must be finite [-], got nan"),
    case("cavity-radius-ahead", lambda: cavity_radius(-0.1, 0.0191, 0.02),
         "cavity_radius: x must be >= 0 [m] (distance aft of the cavitator)"),
    case("cavity-radius-array", lambda: cavity_radius([0.5, -0.1], 0.0191, 0.02),
         "cavity_radius: x must be >= 0 [m] (distance aft of the cavitator)"),
    case("fin-area-zero", lambda: span_for_area(0.0, 2, 0.02, 0.058, 0.06),
         "fin area must be > 0 [m^2], got 0.0"),
    case("fin-area-negative", lambda: span_for_area(-1e-4, 2, 0.02, 0.058, 0.06),
         "fin area must be > 0 [m^2], got -0.0001"),
    case("reading-lift-sign-zero", lambda: SurfaceReading(lift_sign=0),
         "SurfaceReading.lift_sign must be +1 or -1, got 0"),
    case("reading-deflection-sign-bool", lambda: SurfaceReading(deflection_sign=True),
         "SurfaceReading.deflection_sign must be +1 or -1, got True"),
    case("reading-drag-sign-two", lambda: SurfaceReading(drag_sign=2),
         "SurfaceReading.drag_sign must be +1 or -1, got 2"),
    case("reading-deflection-sign-float", lambda: SurfaceReading(deflection_sign=-1.5),
         "SurfaceReading.deflection_sign must be +1 or -1, got -1.5"),
    case("reading-incidence-factor", lambda: SurfaceReading(incidence_factor=3),
         "SurfaceReading.incidence_factor must be 1 or 2, got 3"),
    case("reading-resolution-factor", lambda: SurfaceReading(resolution_factor=2),
         "SurfaceReading.resolution_factor must be 0 or 1, got 2"),
    case("model-vehicle-string", lambda: PitchModel("paper", paper()[1]),
         "PitchModel.vehicle must be a Vehicle", TypeError),
    case("model-op-tuple", lambda: PitchModel(paper()[0], (124.0, 0.02)),
         "PitchModel.op must be an OperatingPoint", TypeError),
    case("model-thrust-nan", lambda: PitchModel(*paper(), thrust=math.nan),
         "PitchModel.thrust must be finite [N], got nan"),
    case("model-thrust-string", lambda: PitchModel(*paper(), thrust="10"),
         "PitchModel.thrust must be a real number [N], got '10'"),
    case("model-with-thrust-inf", lambda: paper_model().with_thrust(math.inf),
         "PitchModel.thrust must be finite [N], got inf"),
    case("model-cavity-too-short", lambda: PitchModel(paper()[0], op_with(sigma=0.2)),
         "the cavity (length 0.4197 m at sigma = 0.2) is shorter than the body behind the cavitator (1.8 "
         "m): lower sigma; this model needs the body inside its cavity"),
    case("model-cavity-too-narrow",
         lambda: PitchModel(replace(paper()[0], cavity=CavityModel(rc_a=0.5, rc_b=0.01)), paper()[1]),
         "the cavity radius at the fins (0.02159 m at sigma = 0.02) is smaller than the body radius "
         "(0.05808 m): the hull is wetted, which this model does not cover"),
    case("model-tail-planes", lambda: PitchModel(paper()[0], op_with(sigma=0.038)),
         "the cavity at sigma = 0.038 does not clear the body at the transom (1.8 m aft of the cavitator): "
         "the tail would plane on the cavity wall; choose a planing model"),
    case("model-tail-always-wetted",
         lambda: PitchModel(replace(paper()[0], components=Components(planing="benchmark")),
                            op_with(sigma=0.038)),
         "the cavity radius at the transom (0.04524 m) does not exceed the body radius (0.05808 m): the "
         "tail is always wetted, outside the planing model"),
    case("model-batch", lambda: PitchModel(paper()[0], op_with(sigma=np.array([0.02, 0.2]))),
         "the cavity (length 0.4197 m at sigma = 0.2) is shorter than the body behind the cavitator (1.8 "
         "m): lower sigma; this model needs the body inside its cavity (sample index 1 of 2, from 0)"),
    case("evaluate-state-length", lambda: paper_model().evaluate(np.zeros(4), np.zeros(2)),
         "expected x of shape (5,) or (N, 5) and u of shape (2,) or (N, 2), got (4,), (2,)"),
    case("evaluate-input-length", lambda: paper_model().evaluate(np.zeros(5), np.zeros(3)),
         "expected x of shape (5,) or (N, 5) and u of shape (2,) or (N, 2), got (5,), (3,)"),
    case("evaluate-state-3d", lambda: paper_model().evaluate(np.zeros((1, 1, 5)), np.zeros(2)),
         "expected x of shape (5,) or (N, 5) and u of shape (2,) or (N, 2), got (1, 1, 5), (2,)"),
    case("evaluate-state-nan",
         lambda: paper_model().evaluate(np.array([124.0, math.nan, 0, 0, 0]), np.zeros(2)),
         "state x contains NaN or inf"),
    case("evaluate-input-inf", lambda: paper_model().evaluate(paper_model().pack(), [0.0, math.inf]),
         "input u contains NaN or inf"),
    case("evaluate-input-complex", lambda: paper_model().evaluate(paper_model().pack(), [1j, 0.0]),
         "input u must be real, got complex values"),
    case("evaluate-batch-rows",
         lambda: PitchModel(paper()[0], op_with(speed=np.array([120.0, 124.0])))
         .evaluate(np.zeros((3, 5)), np.zeros((3, 2))),
         "x has 3 rows for a model of 2 samples"),
    case("evaluate-delayed-nan",
         lambda: PitchModel(with_memory(dk()[0]), dk()[1]).evaluate(np.zeros(4), np.zeros(2),
                                                                    np.array([0, math.nan, 0, 0])),
         "delayed state contains NaN or inf"),
    case("jacobian-state-length", lambda: paper_model().jacobian(np.zeros(4), np.zeros(2)),
         "expected x of shape (5,) or (N, 5) and u of shape (2,) or (N, 2), got (4,), (2,)"),
    case("trim-free-one", lambda: trim(paper_model(), free=("delta_c",)),
         "trim: free must be two of delta_c, delta_f, w, got ('delta_c',)"),
    case("trim-free-repeated", lambda: trim(paper_model(), free=("delta_c", "delta_c")),
         "trim: free must be two of delta_c, delta_f, w, got ('delta_c', 'delta_c')"),
    case("trim-free-theta", lambda: trim(paper_model(), free=("delta_c", "theta")),
         "trim: free must be two of delta_c, delta_f, w, got ('delta_c', 'theta')"),
    case("trim-free-string", lambda: trim(paper_model(), free="w"),
         "trim: free must be two of delta_c, delta_f, w, got ('w',)"),
    case("trim-inputs-one", lambda: trim(paper_model(), inputs=[0.1]),
         "trim: inputs must be two finite deflections [rad], got [0.1]"),
    case("trim-inputs-nan", lambda: trim(paper_model(), free=("delta_f", "w"), inputs=[math.nan, None]),
         "trim: inputs must be two finite deflections [rad], got [nan, None]"),
    case("trim-inputs-inf", lambda: trim(paper_model(), free=("delta_f", "w"), inputs=[math.inf, None]),
         "trim: inputs must be two finite deflections [rad], got [inf, None]"),
    case("trim-fins-inside-cavity",
         lambda: trim(PitchModel(replace(paper()[0], fins=replace(paper()[0].fins, span=0.005)), paper()[1])),
         "no trim exists: the fins are entirely inside the cavity (cavity radius at the fins 0.1173 m >= "
         "fin tip radius 0.06308 m), so they give no force; the vehicle is not controllable by the fins",
         TrimError),
    case("trim-beyond-45-deg", lambda: trim(PitchModel(paper()[0], op_with(speed=10.0))),
         "no trim within +-45 deg of deflection: the iteration reached delta = [6.22, 123.34] deg; the "
         "surfaces cannot carry the weight 58.28 N at 10 m/s", TrimError),
    case("trim-batch", lambda: trim(PitchModel(paper()[0], op_with(speed=np.array([124.0, 10.0])))),
         "no trim within +-45 deg of deflection: the iteration reached delta = [6.22, 123.34] deg; the "
         "surfaces cannot carry the weight 58.28 N at 10 m/s (sample index 1 of 2, from 0)", TrimError),
    case("reduced-unknown-state", lambda: paper_lm().reduced(("w", "alpha")),
         "unknown state in ('w', 'alpha'); states are ('u', 'w', 'q', 'theta', 'z')"),
    case("to-control-batch", lambda: (pytest.importorskip("control"), BATCH_LM.to_control()),
         "LinearModel.to_control needs one model, not a batch"),
    case("linearize-cavity-memory", lambda: linearize(trim(PitchModel(with_memory(dk()[0]), dk()[1]))),
         "the delayed-cavity model (cavity_memory) has no finite-dimensional linearization; linearize the "
         "same vehicle without cavity memory"),
    case("linearize-method", lambda: linearize(trim(paper_model()), method="fd"),
         "method must be 'analytic' or 'numeric', got 'fd'"),
    case("linearize-about-cavity-memory",
         lambda: linearize_about(PitchModel(with_memory(dk()[0]), dk()[1]), np.zeros(4), [0.0, 0.0]),
         "the delayed-cavity model (cavity_memory) has no finite-dimensional linearization; linearize the "
         "same vehicle without cavity memory"),
    case("linearize-about-unknown-state",
         lambda: linearize_about(paper_model(), paper_model().pack(), [0.0, 0.0], states=("w", "alpha")),
         "unknown state in ('w', 'alpha'); states are ('u', 'w', 'q', 'theta', 'z')"),
]


@pytest.mark.parametrize("call, exc, message", MODEL)
def test_model(call, exc, message):
    check_refusal(call, exc, message)


def test_a_gain_file_with_the_old_key_k_is_refused():
    # the gain file's key is gain (README); the undocumented alias "K" of an earlier release is gone
    with pytest.raises(ValueError) as err:
        controller_from_data({"K": [[0.0, 1.0], [1.0, 0.0]], "feedback_states": ["w", "q"]}, paper_lm(), "k.toml")
    assert str(err.value) == ("controller file 'k.toml' needs gain = [[...], ...] and feedback_states = [...] (or "
                              "a gain schedule: speeds, sigmas, gains)")


def test_the_previous_releases_aliases_are_gone():
    from supercav.jobs.simulate import SimJob
    from supercav.simulate.metrics import StepInfo

    for name in ("rise_time_s", "settling_time_s", "overshoot_pct", "dc_gain"):
        assert not hasattr(StepInfo, name), name
    assert not hasattr(SimJob, "design")
