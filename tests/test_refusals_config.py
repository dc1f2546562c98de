"""Refusals of the configuration reader and of the uncertainty layer, each checked by its whole message:

- :func:`supercav.io.config.loads_config` (and :mod:`supercav.io.config_ranges`,
  :mod:`supercav.io.config_uncertainty`): a small TOML text, a valid minimal configuration (or
  ``examples/paper.toml``) with one realistic mistake, for every section: strict keys, types, the ``_deg``
  pairs, the physical ranges, ``[design]``, ``[simulation]``, ``[actuators]``, ``[uncertainty."path"]``
  in each distribution form, ``[uncertainty.correlation]`` and ``[montecarlo]``; ``load_config``,
  ``load_schedule`` and ``dumps_config`` for the path they name and the state they cannot write;
- :mod:`supercav.uncertainty` at its module level: :class:`Distribution` and :class:`UncertaintySpec`
  built directly, the samplers' seed and range checks, the parameter paths (``nominal_value``,
  ``actuator_target``), a draw applied to the vehicle and to the actuators.

Why whole messages: a refusal is user-facing behaviour, and the project's rule is one line that names
the field, the value, the unit and what is allowed.  A partial ``match=`` still passes when a mutation
wraps, upper-cases or drops a piece of the text, so each case states the exact message and the exact
exception type (``ValueError`` itself, not a subclass).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from helpers import MINIMAL_VEHICLE
from supercav.io.config import dumps_config, load_config, load_schedule, loads_config
from supercav.jobs.spec import SimulationSettings
from supercav.simulate.closedloop import Actuator
from supercav.uncertainty import (actuator_overrides, actuator_target, apply_actuators, apply_values,
                                  check_actuator_values, check_seed, nominal_value,
                                  sample_uniforms, sample_values)
from supercav.uncertainty.distributions import Distribution, UncertaintySpec
from supercav.vehicle import preset

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"

#: A valid configuration with the five required sections (mass from the density ratio).
MINIMAL = MINIMAL_VEHICLE


def sub(old: str, new: str) -> str:
    """MINIMAL with one line replaced (the line must be there)."""
    assert old in MINIMAL, old
    return MINIMAL.replace(old, new, 1)


def add(text: str) -> str:
    """MINIMAL with sections appended."""
    return MINIMAL + text


def case(id_, value, message, exc=ValueError):
    return pytest.param(value, exc, message, id=id_)


def check_refusal(call, exc, message):
    with pytest.raises(exc) as err:
        call()
    assert err.type is exc
    assert str(err.value) == message


# -- the sections of the vehicle: keys, types, ranges -------------------------------------------------

SECTIONS = [
    case("unknown-section", add("[fin]\nchord = 0.02\n"),
         "unknown key(s) 'fin' in the configuration (allowed: operating_point, cavitator, body, fins, "
         "mass, water, cavity, components, readings, design, simulation, actuators, open_loop, "
         "closed_loop, montecarlo, uncertainty)"),
    case("unknown-key", sub("chord = 0.02", "chord = 0.02\nwidth = 0.1"),
         "unknown key(s) 'width' in [fins] (allowed: chord, span, distance, count, effectiveness)"),
    case("section-not-a-table",
         sub("[operating_point]\nspeed = 124.0\nsigma = 0.02\n", "operating_point = 3\n"),
         "[operating_point] must be a table, got int"),
    case("missing-section", sub("[cavitator]\nradius = 0.0191\n", ""),
         "config: missing section [cavitator]"),
    case("missing-key", sub("length = 1.8\n", ""),
         "[body] is missing key(s): length"),
    case("number-as-string", sub("speed = 124.0", 'speed = "124"'),
         "[operating_point].speed must be a number, got '124'"),
    case("number-as-bool", sub("speed = 124.0", "speed = true"),
         "[operating_point].speed must be a number, got True"),
    case("integer-beyond-float", sub("speed = 124.0", "speed = " + "9" * 400),
         "[operating_point].speed must be finite, got an integer of 400 digits"),
    case("speed-inf", sub("speed = 124.0", "speed = inf"),
         "[operating_point].speed must be finite, got inf"),
    case("sigma-nan", sub("sigma = 0.02", "sigma = nan"),
         "[operating_point].sigma must be finite, got nan"),
    case("speed-zero", sub("speed = 124.0", "speed = 0.0"),
         "OperatingPoint.speed must be > 0 [m/s], got 0.0"),
    case("speed-supersonic", sub("speed = 124.0", "speed = 2000.0"),
         "[operating_point].speed must be > 0 and <= 1500 [m/s] (the model is incompressible: below the "
         "speed of sound in water, about 1480 m/s), got 2000.0"),
    case("sigma-above-one", sub("sigma = 0.02", "sigma = 1.5"),
         "[operating_point].sigma must be > 0 and <= 1 [-] (a supercavity needs a small cavitation number; "
         "the cavity formulas hold for sigma << 1), got 1.5"),
    case("cavitator-radius-range", sub("radius = 0.0191", "radius = 250.0"),
         "[cavitator].radius must be > 0 and <= 200 [m] (beyond any underwater vehicle, the largest of "
         "which are 175 m long), got 250.0"),
    case("cavitator-station-range", sub("radius = 0.0191", "radius = 0.0191\nstation = 300.0"),
         "[cavitator].station must be >= 0 and <= 200 [m aft of the nose] (beyond any underwater vehicle, "
         "the largest of which are 175 m long), got 300.0"),
    case("drag-coefficient-range", sub("radius = 0.0191", "radius = 0.0191\ndrag_coefficient = 2.5"),
         "[cavitator].drag_coefficient must be > 0 and <= 2 [-] (a disk cavitator has 0.82; no bluff body "
         "exceeds about 2), got 2.5"),
    case("body-length-range", sub("length = 1.8", "length = 250"),
         "[body].length must be > 0 and <= 200 [m] (beyond any underwater vehicle, the largest of which "
         "are 175 m long), got 250.0"),
    case("fin-chord-range", sub("chord = 0.02", "chord = 201.0"),
         "[fins].chord must be > 0 and <= 200 [m] (beyond any underwater vehicle, the largest of which are "
         "175 m long), got 201.0"),
    case("fin-effectiveness-range", sub("distance = 1.2", "distance = 1.2\neffectiveness = 150.0"),
         "[fins].effectiveness must be > 0 and <= 100 [-] (fin force per unit cavitator force; the "
         "benchmark's is 0.5), got 150.0"),
    case("fin-count-zero", sub("distance = 1.2", "distance = 1.2\ncount = 0"),
         "[fins].count must be an integer in [1, 64], got 0"),
    case("fin-count-float", sub("distance = 1.2", "distance = 1.2\ncount = 2.0"),
         "[fins].count must be an integer in [1, 64], got 2.0"),
    case("fin-count-bool", sub("distance = 1.2", "distance = 1.2\ncount = true"),
         "[fins].count must be an integer in [1, 64], got True"),
    case("fin-count-too-many", sub("distance = 1.2", "distance = 1.2\ncount = 100"),
         "[fins].count must be an integer in [1, 64], got 100"),
    case("mass-range", sub("density_ratio = 2.0", "mass = 2e8\npitch_inertia = 0.5\ncg_station = 1.1"),
         "[mass].mass must be > 0 and <= 1e+08 [kg] (heavier than any vessel afloat), got 200000000.0"),
    case("pitch-inertia-range",
         sub("density_ratio = 2.0", "mass = 6.0\npitch_inertia = 2e12\ncg_station = 1.1"),
         "[mass].pitch_inertia must be > 0 and <= 1e+12 [kg m^2] (that of a 1e8 kg body 200 m long), got "
         "2000000000000.0"),
    case("cg-station-range",
         sub("density_ratio = 2.0", "mass = 6.0\npitch_inertia = 0.5\ncg_station = 250.0"),
         "[mass].cg_station must be >= 0 and <= 200 [m aft of the nose] (beyond any underwater vehicle, "
         "the largest of which are 175 m long), got 250.0"),
    case("mass-missing-cg", sub("density_ratio = 2.0", "mass = 6.0\npitch_inertia = 0.5"),
         "[mass] is missing key(s): cg_station"),
    case("mass-and-density-ratio", sub("density_ratio = 2.0", "density_ratio = 2.0\nmass = 6.0"),
         "[mass]: give either density_ratio or mass, pitch_inertia and cg_station, not both"),
    case("density-ratio-range", sub("density_ratio = 2.0", "density_ratio = 30.0"),
         "[mass].density_ratio must be > 0 and <= 25 [-] (vehicle over water density; tungsten, the "
         "densest structural metal, is 19.3), got 30.0"),
    case("density-ratio-string", sub("density_ratio = 2.0", 'density_ratio = "2"'),
         "[mass].density_ratio must be a number, got '2'"),
    case("water-density-range", add("[water]\ndensity = 50.0\n"),
         "[water].density must be >= 100 and <= 2000 [kg/m^3] (a liquid: fresh water 1000, sea water 1025, "
         "dense brines 1300), got 50.0"),
    case("water-gravity-range", add("[water]\ngravity = 981.0\n"),
         "[water].gravity must be > 0 and <= 100 [m/s^2] (Earth's is 9.81), got 981.0"),
    case("water-unknown-key", add("[water]\ntemperature = 20.0\n"),
         "unknown key(s) 'temperature' in [water] (allowed: density, gravity)"),
    case("cavity-model-unknown", add('[cavity]\nmodel = "logvinovich"\n'),
         "[cavity] model must be 'paper' or 'benchmark', got 'logvinovich'"),
    case("cavity-model-integer", add("[cavity]\nmodel = 1\n"),
         "[cavity] model must be 'paper' or 'benchmark', got 1"),
    case("cavity-key-of-the-other-model", add('[cavity]\nmodel = "benchmark"\nrc_a = 3.6\n'),
         "unknown key(s) 'rc_a' in [cavity] (model = 'benchmark') (allowed: half_length_a, half_length_b, "
         "neck_c, exponent)"),
    case("cavity-benchmark-key-in-paper", add("[cavity]\nneck_c = 4.5\n"),
         "unknown key(s) 'neck_c' in [cavity] (model = 'paper') (allowed: rc_a, rc_b, l_a, l_b, x1_over_rn)"),
    case("cavity-coefficient-range", add("[cavity]\nrc_a = 500.0\n"),
         "[cavity].rc_a must be > 0 and <= 100 [-] (an empirical coefficient of order one), got 500.0"),
    case("cavity-exponent-range", add('[cavity]\nmodel = "benchmark"\nexponent = 250.0\n'),
         "[cavity].exponent must be > 0 and <= 100 [-] (an empirical coefficient of order one), got 250.0"),
    case("cavity-coefficient-zero", add("[cavity]\nrc_b = 0.0\n"),
         "CavityModel.rc_b must be > 0 [-], got 0.0"),
    case("components-memory-string", add('[components]\ncavity_memory = "yes"\n'),
         "[components].cavity_memory must be true or false, got 'yes'"),
    case("components-choice-bool", add("[components]\nplaning = false\n"),
         "[components].planing must be a string, got False"),
    case("components-choice-unknown", add('[components]\ncavitator = "cone"\n'),
         "Components.cavitator must be one of paper, linear, linear-v2; got 'cone'"),
    case("components-unknown-key", add('[components]\nactuators = "ideal"\n'),
         "unknown key(s) 'actuators' in [components] (allowed: cavitator, fins, planing, speed, "
         "kinematics, reference, cavity_memory)"),
    case("components-memory-without-planing", add("[components]\ncavity_memory = true\n"),
         "Components.cavity_memory needs a planing model (it only changes the planing force)"),
    case("readings-not-a-table", "readings = 3\n" + MINIMAL,
         "[readings] must be a table, got int"),
    case("readings-surface-not-a-table", add('[readings]\ncavitator = "disk"\n'),
         "[readings.cavitator] must be a table, got str"),
    case("readings-unknown-surface", add("[readings.rudder]\nlift_sign = 1\n"),
         "unknown key(s) 'rudder' in [readings] (allowed: cavitator, fins)"),
    case("readings-name-unknown", add('[readings.cavitator]\nname = "cone"\n'),
         "[readings.cavitator].name must be one of 'paper', 'disk', got 'cone'"),
    case("readings-fins-name", add('[readings.fins]\nname = "disk"\n'),
         "[readings.fins].name must be one of 'paper', got 'disk'"),
    case("readings-float", add("[readings.fins]\nlift_sign = 1.0\n"),
         "[readings.fins].lift_sign must be an integer, got 1.0"),
    case("readings-bool", add("[readings.fins]\nincidence_factor = true\n"),
         "[readings.fins].incidence_factor must be an integer, got True"),
    case("readings-unknown-key", add("[readings.fins]\nsign = 1\n"),
         "unknown key(s) 'sign' in [readings.fins] (allowed: lift_sign, deflection_sign, drag_sign, "
         "incidence_factor, resolution_factor, name)"),
    case("readings-sign-value", add("[readings.cavitator]\nlift_sign = 0\n"),
         "SurfaceReading.lift_sign must be +1 or -1, got 0"),
    case("readings-factor-value", add("[readings.fins]\nresolution_factor = 2\n"),
         "SurfaceReading.resolution_factor must be 0 or 1, got 2"),
    case("vehicle-cavitator-too-large", sub("radius = 0.0191", "radius = 0.06"),
         "cavitator radius Rn = 0.06 m must be smaller than the body radius R = 0.05808 m"),
    case("vehicle-fins-beyond-tail", sub("distance = 1.2", "distance = 2.0"),
         "fins at 2.0 m aft of the nose (Fins.distance = 2.0 m) lie beyond the body length 1.8 m"),
    case("malformed", add("[mass]\n"),
         "config: malformed TOML: Cannot declare ('mass',) twice (at line 16, column 6)"),
    case("nested-too-deeply", "x = " + "[" * 5000 + "]" * 5000 + "\n",
         "config: malformed TOML: values nested too deeply"),
]


@pytest.mark.parametrize("text, exc, message", SECTIONS)
def test_vehicle_sections(text, exc, message):
    check_refusal(lambda: loads_config(text), exc, message)


# -- [design], [simulation], [open_loop], [closed_loop], [actuators] ---------------------------------

SETTINGS = [
    case("design-poles-and-damping", add("[design]\npoles = [[-1.0, 0.0], [-2.0, 0.0]]\ndamping = 0.7\n"),
         "[design]: give either poles or natural_frequency/damping, not both"),
    case("design-poles-triple", add("[design]\npoles = [[-1.0, 0.0, 1.0]]\n"),
         "[design] poles must be a list of [re, im] pairs [rad/s]"),
    case("design-poles-flat", add("[design]\npoles = [-1.0, -2.0]\n"),
         "[design] poles must be a list of [re, im] pairs [rad/s]"),
    case("design-poles-string", add('[design]\npoles = [["-1", 0.0]]\n'),
         "[design] poles.re must be a number, got '-1'"),
    case("design-poles-re-range", add("[design]\npoles = [[-2e7, 0.0], [-1.0, 0.0]]\n"),
         "[design] poles.re must be in [-1e+07, 1e+07] [rad/s] (beyond 1e7 rad/s (1.6 MHz) no actuator or "
         "sampled controller follows), got -20000000.0"),
    case("design-poles-im-range", add("[design]\npoles = [[-1.0, 3e7], [-1.0, -3e7]]\n"),
         "[design] poles.im must be in [-1e+07, 1e+07] [rad/s] (beyond 1e7 rad/s (1.6 MHz) no actuator or "
         "sampled controller follows), got 30000000.0"),
    case("design-natural-frequency-zero", add("[design]\nnatural_frequency = 0.0\n"),
         "[design].natural_frequency must be > 0 and <= 1e+07 [rad/s] (beyond 1e7 rad/s (1.6 MHz) no "
         "actuator or sampled controller follows), got 0.0"),
    case("design-natural-frequency-range", add("[design]\nnatural_frequency = 2e7\n"),
         "[design].natural_frequency must be > 0 and <= 1e+07 [rad/s] (beyond 1e7 rad/s (1.6 MHz) no "
         "actuator or sampled controller follows), got 20000000.0"),
    case("design-damping-negative", add("[design]\ndamping = -0.7\n"),
         "[design].damping must be > 0 and <= 100 [-] (a damping ratio; 0.7 is the usual choice), got -0.7"),
    case("design-damping-string", add('[design]\ndamping = "0.7"\n'),
         "[design].damping must be a number, got '0.7'"),
    case("design-gain-scalar", add("[design]\ngain = 5.0\n"),
         "[design] gain must be a list of rows (one per input) [rad per state unit]"),
    case("design-gain-empty", add("[design]\ngain = []\n"),
         "[design] gain must be a list of rows (one per input) [rad per state unit]"),
    case("design-gain-row-scalar", add("[design]\ngain = [[1.0, 2.0], 3.0]\n"),
         "[design] gain must be a list of rows (one per input) [rad per state unit]"),
    case("design-gain-ragged", add("[design]\ngain = [[1.0, 2.0], [3.0]]\n"),
         "[design] gain rows must have the same length (one entry per feedback state)"),
    case("design-feedback-empty", add("[design]\nfeedback_states = []\n"),
         "[design] feedback_states must be a non-empty list of state names"),
    case("design-feedback-integer", add('[design]\nfeedback_states = ["w", 2]\n'),
         "[design] feedback_states must be a non-empty list of state names"),
    case("design-feedback-string", add('[design]\nfeedback_states = "w"\n'),
         "[design] feedback_states must be a non-empty list of state names"),
    case("design-lqr-q-scalar", add("[design]\nlqr_q = 1.0\n"),
         "[design] lqr_q must be a list of numbers, got 1.0"),
    case("design-unknown-key", add("[design]\nzeta = 0.7\n"),
         "unknown key(s) 'zeta' in [design] (allowed: poles, natural_frequency, damping, gain, "
         "feedback_states, lqr_q, lqr_r)"),
    case("schedule-empty-path", add('[simulation]\nschedule = ""\n'),
         "[simulation] schedule must be the path of a gain schedule file (supercav schedule), got ''"),
    case("schedule-integer", add("[simulation]\nschedule = 1\n"),
         "[simulation] schedule must be the path of a gain schedule file (supercav schedule), got 1"),
    case("controller-unknown", add('[simulation]\ncontroller = "pid"\n'),
         "[simulation].controller must be one of place, lqr, gain, none, schedule, got 'pid'"),
    case("controller-integer", add("[simulation]\ncontroller = 1\n"),
         "[simulation].controller must be one of place, lqr, gain, none, schedule, got 1"),
    case("controller-gain-without-gain", add('[simulation]\ncontroller = "gain"\n'),
         "controller 'gain' needs [design] gain = [[...], [...]] (rad per state unit)"),
    case("seed-negative", add("[simulation]\nseed = -1\n"),
         "[simulation].seed must be an integer in [0, 2^63), got -1"),
    case("seed-float", add("[simulation]\nseed = 1.5\n"),
         "[simulation].seed must be an integer in [0, 2^63), got 1.5"),
    case("seed-bool", add("[simulation]\nseed = true\n"),
         "[simulation].seed must be an integer in [0, 2^63), got True"),
    case("seed-2-to-63", add("[simulation]\nseed = 9223372036854775808\n"),
         "[simulation].seed must be an integer in [0, 2^63), got 9223372036854775808"),
    case("simulation-t-end-string", add('[simulation]\nt_end = "1 s"\n'),
         "[simulation].t_end must be a number, got '1 s'"),
    case("noise-std-string", add('[simulation]\nnoise_std = "0.1"\n'),
         "[simulation].noise_std must be a number, got '0.1'"),
    case("noise-std-entry", add('[simulation]\nnoise_std = [0.1, "a"]\n'),
         "[simulation] noise_std[1] must be a number, got 'a'"),
    case("noise-std-nan", add("[simulation]\nnoise_std = nan\n"),
         "[simulation].noise_std must be finite, got nan"),
    case("initial-theta-both", add("[simulation]\ninitial_theta = 0.01\ninitial_theta_deg = 1.0\n"),
         "[simulation]: give initial_theta [rad] or initial_theta_deg [deg], not both"),
    case("initial-w-string", add('[simulation]\ninitial_w = "0.5"\n'),
         "[simulation].initial_w must be a number, got '0.5'"),
    case("initial-q-inf", add("[simulation]\ninitial_q = -inf\n"),
         "[simulation].initial_q must be finite, got -inf"),
    case("initial-theta-deg-string", add('[simulation]\ninitial_theta_deg = "1"\n'),
         "[simulation].initial_theta_deg must be a number, got '1'"),
    case("snapshots-scalar", add("[simulation]\nsnapshots = 0.1\n"),
         "[simulation] snapshots must be a list of numbers, got 0.1"),
    case("snapshots-entry", add("[simulation]\nsnapshots = [0.1, true]\n"),
         "[simulation] snapshots[1] must be a number, got True"),
    case("simulation-unknown-key", add("[simulation]\nduration = 1.0\n"),
         "unknown key(s) 'duration' in [simulation] (allowed: t_end, dt, control_period, noise_std, seed, "
         "controller, initial_w, initial_q, initial_theta, initial_theta_deg, initial_z, initial_u, "
         "snapshots, schedule)"),
    case("open-loop-step-both", add("[open_loop]\nstep = 0.01\nstep_deg = 1.0\n"),
         "[open_loop]: give step [rad] or step_deg [deg], not both"),
    case("open-loop-step-string", add('[open_loop]\nstep = "1 deg"\n'),
         "[open_loop].step must be a number, got '1 deg'"),
    case("open-loop-step-deg-range", add("[open_loop]\nstep_deg = 60.0\n"),
         "[open_loop].step_deg must be > 0 and <= 45 [deg] (the force models hold up to 45 deg; trim "
         "refuses more), got 60.0"),
    case("open-loop-step-deg-bool", add("[open_loop]\nstep_deg = true\n"),
         "[open_loop].step_deg must be a number, got True"),
    case("open-loop-t-end-string", add('[open_loop]\nt_end = "1.2"\n'),
         "[open_loop].t_end must be a number, got '1.2'"),
    case("closed-loop-t-end-list", add("[closed_loop]\nt_end = [0.1]\n"),
         "[closed_loop].t_end must be a number, got [0.1]"),
    case("closed-loop-unknown-key", add("[closed_loop]\nstep_deg = 1.0\n"),
         "unknown key(s) 'step_deg' in [closed_loop] (allowed: t_end)"),
    case("actuators-deflection-both",
         add("[actuators]\ndeflection_limit = 0.3\ndeflection_limit_deg = 20.0\n"),
         "[actuators]: give deflection_limit [rad] or deflection_limit_deg [deg], not both"),
    case("actuators-rate-both", add("[actuators.delta_f]\nrate_limit = 5.0\nrate_limit_deg = 300.0\n"),
         "[actuators.delta_f]: give rate_limit [rad/s] or rate_limit_deg [deg/s], not both"),
    case("design-gain-entry", add('[design]\nfeedback_states = ["w", "q"]\ngain = [[1.0, 2.0], [3.0, "x"]]\n'),
         "[design] gain[1][1] must be a number, got 'x'"),
    case("actuators-unknown-key", add("[actuators]\nlag = 0.005\n"),
         "unknown key(s) 'lag' in [actuators] (allowed: deflection_limit, deflection_limit_deg, "
         "rate_limit, rate_limit_deg, time_constant, delta_c, delta_f)"),
    case("actuators-input-unknown-key", add("[actuators.delta_f]\nlag = 0.005\n"),
         "unknown key(s) 'lag' in [actuators.delta_f] (allowed: deflection_limit, deflection_limit_deg, "
         "rate_limit, rate_limit_deg, time_constant)"),
    case("actuators-input-not-a-table", add("[actuators]\ndelta_c = 0.3\n"),
         "[actuators.delta_c] must be a table"),
    case("actuators-string", add('[actuators]\ntime_constant = "5 ms"\n'),
         "[actuators].time_constant must be a number, got '5 ms'"),
    case("actuators-inf", add("[actuators]\nrate_limit = inf\n"),
         "[actuators].rate_limit must be finite, got inf"),
    case("actuators-deflection-range", add("[actuators]\ndeflection_limit = 2.0\n"),
         "[actuators].deflection_limit must be > 0 and <= 1.5708 [rad] (a surface turned beyond 90 deg "
         "faces backwards), got 2.0"),
    case("actuators-deflection-deg-range", add("[actuators]\ndeflection_limit_deg = 120.0\n"),
         "[actuators].deflection_limit_deg must be > 0 and <= 90 [deg] (a surface turned beyond 90 deg "
         "faces backwards), got 120.0"),
    case("actuators-rate-range", add("[actuators.delta_c]\nrate_limit = 2e5\n"),
         "[actuators.delta_c].rate_limit must be > 0 and <= 100000 [rad/s] (beyond any servo (fast fin "
         "servos reach about 50 rad/s)), got 200000.0"),
    case("actuators-rate-deg-range", add("[actuators]\nrate_limit_deg = 1e7\n"),
         "[actuators].rate_limit_deg must be > 0 and <= 6e+06 [deg/s] (beyond any servo (fast fin servos "
         "reach about 3000 deg/s)), got 10000000.0"),
    case("actuators-time-constant-range", add("[actuators]\ntime_constant = 20.0\n"),
         "[actuators].time_constant must be >= 0 and <= 10 [s] (an actuator lag; 0: ideal), got 20.0"),
]


@pytest.mark.parametrize("text, exc, message", SETTINGS)
def test_settings_sections(text, exc, message):
    check_refusal(lambda: loads_config(text), exc, message)


# -- [uncertainty."path"], [uncertainty.correlation], [montecarlo] ------------------------------------

def unc(path: str, body: str) -> str:
    return add(f'[uncertainty."{path}"]\n{body}')


#: Two random parameters, the start of every correlation case.
TWO = unc("mass.mass", 'distribution = "normal"\nrel_std = 0.05\n') + \
    '[uncertainty."mass.pitch_inertia"]\ndistribution = "normal"\nrel_std = 0.05\n'


def corr(parameters: str, matrix: str, before: str = TWO) -> str:
    return before + f"[uncertainty.correlation]\nparameters = {parameters}\nmatrix = {matrix}\n"


UNCERTAINTY = [
    case("uncertainty-not-a-table", "uncertainty = 3\n" + MINIMAL,
         "[uncertainty] must be a table of parameter tables"),
    case("montecarlo-not-a-table", "montecarlo = 3\n" + MINIMAL,
         "[montecarlo] must be a table"),
    case("path-unquoted",
         add('[uncertainty.operating_point.speed]\ndistribution = "normal"\nrel_std = 0.05\n'),
         "unknown parameter 'operating_point' in [uncertainty] (quote the dotted name: "
         '[uncertainty."section.field"])'),
    case("path-without-section", add("[uncertainty]\nspeed = 0.05\n"),
         "unknown parameter 'speed' in [uncertainty]"),
    case("path-fins-area", unc("fins.area", 'distribution = "normal"\nrel_std = 0.05\n'),
         "unknown parameter 'fins.area': the planform area chord * span of one fin is 'fins.planform_area' "
         "(the fin force uses the immersed area, which follows the cavity)"),
    case("path-unknown-field", unc("mass.weight", 'distribution = "normal"\nrel_std = 0.05\n'),
         "unknown parameter 'mass.weight'; uncertain parameters are operating_point.speed, "
         "operating_point.sigma, cavitator.radius, cavitator.station, cavitator.drag_coefficient, "
         "body.radius, body.length, fins.chord, fins.span, fins.distance, fins.effectiveness, "
         "fins.planform_area, mass.mass, mass.pitch_inertia, mass.cg_station, water.density, "
         "water.gravity, cavity.rc_a, cavity.rc_b, cavity.l_a, cavity.l_b, cavity.x1_over_rn, "
         "actuators.[<input>.]<field>"),
    case("path-not-a-table", add('[uncertainty]\n"mass.mass" = 0.05\n'),
         '[uncertainty."mass.mass"] must be a table with a distribution key'),
    case("distribution-missing", unc("mass.mass", "rel_std = 0.05\n"),
         '[uncertainty."mass.mass"]: distribution must be one of normal, truncnormal, uniform, lognormal, '
         "grid or a continuous family of scipy.stats (norm, lognorm, gamma, beta, ...), got None"),
    case("distribution-unknown", unc("mass.mass", 'distribution = "gaussian"\nrel_std = 0.05\n'),
         '[uncertainty."mass.mass"]: distribution must be one of normal, truncnormal, uniform, lognormal, '
         "grid or a continuous family of scipy.stats (norm, lognorm, gamma, beta, ...), got 'gaussian'"),
    case("distribution-discrete", unc("mass.mass", 'distribution = "poisson"\nmu = 3\n'),
         '[uncertainty."mass.mass"]: distribution must be one of normal, truncnormal, uniform, lognormal, '
         "grid or a continuous family of scipy.stats (norm, lognorm, gamma, beta, ...), got 'poisson'"),
    case("normal-unknown-key", unc("mass.mass", 'distribution = "normal"\nrel_std = 0.05\nlow = 0.0\n'),
         "unknown key(s) 'low' in [uncertainty.\"mass.mass\"] (allowed for normal: mean, std, rel_std)"),
    case("normal-std-string", unc("mass.mass", 'distribution = "normal"\nstd = "0.3 kg"\n'),
         "[uncertainty.\"mass.mass\"].std must be a number, got '0.3 kg'"),
    case("normal-std-inf", unc("mass.mass", 'distribution = "normal"\nstd = inf\n'),
         '[uncertainty."mass.mass"].std must be finite, got inf'),
    case("normal-mean-nan", unc("mass.mass", 'distribution = "normal"\nmean = nan\nstd = 0.3\n'),
         '[uncertainty."mass.mass"].mean must be finite, got nan'),
    case("normal-std-and-rel-std", unc("mass.mass", 'distribution = "normal"\nstd = 0.3\nrel_std = 0.05\n'),
         '[uncertainty."mass.mass"]: give exactly one of std [parameter unit] or rel_std [-]'),
    case("normal-no-spread", unc("mass.mass", 'distribution = "normal"\nmean = 6.0\n'),
         '[uncertainty."mass.mass"]: give exactly one of std [parameter unit] or rel_std [-]'),
    case("normal-rel-std-negative", unc("mass.mass", 'distribution = "normal"\nrel_std = -0.05\n'),
         '[uncertainty."mass.mass"]: rel_std must be >= 0, got -0.05'),
    case("normal-std-negative", unc("mass.mass", 'distribution = "normal"\nstd = -0.3\n'),
         '[uncertainty."mass.mass"]: std must be >= 0, got -0.3'),
    case("truncnormal-no-bounds", unc("mass.mass", 'distribution = "truncnormal"\nrel_std = 0.05\n'),
         '[uncertainty."mass.mass"]: truncnormal needs low and/or high'),
    case("truncnormal-bounds-reversed",
         unc("mass.mass", 'distribution = "truncnormal"\nrel_std = 0.05\nlow = 7.0\nhigh = 5.0\n'),
         '[uncertainty."mass.mass"]: truncnormal needs low < high, got low = 7.0, high = 5.0'),
    case("truncnormal-constant-outside",
         unc("operating_point.speed", 'distribution = "truncnormal"\nstd = 0.0\nlow = 130.0\nhigh = 140.0\n'),
         '[uncertainty."operating_point.speed"]: with std = 0 the mean 124.0 must lie in [low, high]'),
    case("truncnormal-far-tail",
         unc("operating_point.speed", 'distribution = "truncnormal"\nstd = 1.0\nlow = 160.0\nhigh = 170.0\n'),
         '[uncertainty."operating_point.speed"]: the bounds [160.0, 170.0] lie more than 30 std from the '
         "mean 124.0: no probability mass"),
    case("truncnormal-no-mass",
         unc("operating_point.speed",
             'distribution = "truncnormal"\nstd = 1.0\nlow = 1000.0\nhigh = 1100.0\n'),
         '[uncertainty."operating_point.speed"]: [low, high] = [1000.0, 1100.0] holds no probability of '
         "the norm distribution {'loc': 124.0, 'scale': 1.0}"),
    case("uniform-scipy-and-bounds",
         unc("mass.mass", 'distribution = "uniform"\nloc = 5.0\nscale = 2.0\nlow = 5.0\n'),
         '[uncertainty."mass.mass"]: give loc and scale (scipy form) or low and high, not both'),
    case("uniform-low-only", unc("mass.mass", 'distribution = "uniform"\nlow = 5.0\n'),
         '[uncertainty."mass.mass"]: give low and high, or half_width / rel_half_width'),
    case("uniform-bounds-and-half-width",
         unc("mass.mass", 'distribution = "uniform"\nlow = 5.0\nhigh = 7.0\nhalf_width = 1.0\n'),
         '[uncertainty."mass.mass"]: give low and high, or half_width / rel_half_width'),
    case("uniform-nothing", unc("mass.mass", 'distribution = "uniform"\n'),
         '[uncertainty."mass.mass"]: give low and high, or one of half_width / rel_half_width'),
    case("uniform-both-half-widths",
         unc("mass.mass", 'distribution = "uniform"\nhalf_width = 1.0\nrel_half_width = 0.1\n'),
         '[uncertainty."mass.mass"]: give low and high, or one of half_width / rel_half_width'),
    case("uniform-half-width-negative", unc("mass.mass", 'distribution = "uniform"\nhalf_width = -1.0\n'),
         '[uncertainty."mass.mass"]: the half width must be >= 0, got -1.0'),
    case("uniform-bounds-reversed", unc("mass.mass", 'distribution = "uniform"\nlow = 7.0\nhigh = 5.0\n'),
         '[uncertainty."mass.mass"]: uniform needs low <= high, got low = 7.0, high = 5.0'),
    case("uniform-scale-zero", unc("mass.mass", 'distribution = "uniform"\nloc = 5.0\nscale = 0.0\n'),
         '[uncertainty."mass.mass"]: scale must be > 0, got 0.0'),
    case("uniform-unknown-key", unc("mass.mass", 'distribution = "uniform"\nwidth = 1.0\n'),
         "unknown key(s) 'width' in [uncertainty.\"mass.mass\"] (allowed for uniform: low, high, "
         "half_width, rel_half_width, loc, scale)"),
    case("lognormal-nominal-zero", unc("cavitator.station", 'distribution = "lognormal"\nlog_std = 0.1\n'),
         '[uncertainty."cavitator.station"]: lognormal needs a median > 0, got 0.0'),
    case("lognormal-median-negative",
         unc("mass.mass", 'distribution = "lognormal"\nmedian = -6.0\nlog_std = 0.1\n'),
         '[uncertainty."mass.mass"]: lognormal needs a median > 0, got -6.0'),
    case("lognormal-no-log-std", unc("mass.mass", 'distribution = "lognormal"\n'),
         '[uncertainty."mass.mass"]: lognormal needs log_std [-]'),
    case("lognormal-log-std-negative", unc("mass.mass", 'distribution = "lognormal"\nlog_std = -0.1\n'),
         '[uncertainty."mass.mass"]: log_std must be >= 0, got -0.1'),
    case("lognormal-log-std-huge", unc("mass.mass", 'distribution = "lognormal"\nlog_std = 25.0\n'),
         '[uncertainty."mass.mass"]: log_std = 25.0 spreads the draws over more than e^20 = 5e8 times the '
         "median either way; allowed: 0 <= log_std <= 20"),
    case("lognormal-unknown-key", unc("mass.mass", 'distribution = "lognormal"\nstd = 0.1\n'),
         "unknown key(s) 'std' in [uncertainty.\"mass.mass\"] (allowed for lognormal: median, log_std)"),
    case("grid-values-and-linspace",
         unc("mass.mass", 'distribution = "grid"\nvalues = [5.0, 6.0]\nnum = 3\n'),
         '[uncertainty."mass.mass"]: give values, or start, stop and num, not both'),
    case("grid-values-empty", unc("mass.mass", 'distribution = "grid"\nvalues = []\n'),
         '[uncertainty."mass.mass"].values must be a non-empty list of numbers'),
    case("grid-values-scalar", unc("mass.mass", 'distribution = "grid"\nvalues = 6.0\n'),
         '[uncertainty."mass.mass"].values must be a non-empty list of numbers'),
    case("grid-no-stop", unc("mass.mass", 'distribution = "grid"\nstart = 5.0\nnum = 3\n'),
         '[uncertainty."mass.mass"]: grid needs values = [...] or start, stop and num'),
    case("grid-num-zero", unc("mass.mass", 'distribution = "grid"\nstart = 5.0\nstop = 7.0\nnum = 0\n'),
         '[uncertainty."mass.mass"].num must be an integer in [1, 1000000], got 0'),
    case("grid-num-float", unc("mass.mass", 'distribution = "grid"\nstart = 5.0\nstop = 7.0\nnum = 3.0\n'),
         '[uncertainty."mass.mass"].num must be an integer in [1, 1000000], got 3.0'),
    case("grid-start-string", unc("mass.mass", 'distribution = "grid"\nstart = "5"\nstop = 7.0\nnum = 3\n'),
         "[uncertainty.\"mass.mass\"].start must be a number, got '5'"),
    case("scipy-unknown-key", unc("mass.mass", 'distribution = "gamma"\nmean = 6.0\n'),
         "unknown key(s) 'mean' in [uncertainty.\"mass.mass\"] (allowed for gamma: a, loc, scale, low, "
         "high)"),
    case("scipy-no-shape", unc("mass.mass", 'distribution = "gamma"\nscale = 2.0\n'),
         '[uncertainty."mass.mass"]: gamma needs its shape parameter(s) a'),
    case("scipy-scale-zero", unc("mass.mass", 'distribution = "gamma"\na = 2.0\nscale = 0.0\n'),
         '[uncertainty."mass.mass"]: scale must be > 0, got 0.0'),
    case("scipy-outside-domain", unc("mass.mass", 'distribution = "gamma"\na = -2.0\n'),
         "[uncertainty.\"mass.mass\"]: the parameters {'a': -2.0, 'loc': 0.0, 'scale': 1.0} are outside "
         "the domain of gamma"),
    case("scipy-bounds-reversed",
         unc("mass.mass", 'distribution = "norm"\nloc = 6.0\nscale = 0.3\nlow = 7.0\nhigh = 6.5\n'),
         '[uncertainty."mass.mass"]: truncation needs low < high, got low = 7.0, high = 6.5'),
    case("scipy-bounds-outside-support",
         unc("mass.mass", 'distribution = "beta"\na = 2.0\nb = 2.0\nlow = 3.0\nhigh = 4.0\n'),
         '[uncertainty."mass.mass"]: [low, high] = [3.0, 4.0] holds no probability of the beta '
         "distribution {'a': 2.0, 'b': 2.0, 'loc': 0.0, 'scale': 1.0}"),
    case("scipy-norm-bound-far",
         unc("mass.mass", 'distribution = "norm"\nloc = 6.0\nscale = 0.1\nhigh = 2.0\n'),
         '[uncertainty."mass.mass"]: [low, high] = [-inf, 2.0] holds no probability of the norm '
         "distribution {'loc': 6.0, 'scale': 0.1}"),
    case("planform-area-with-chord",
         unc("fins.planform_area", 'distribution = "normal"\nrel_std = 0.05\n')
         + '[uncertainty."fins.chord"]\ndistribution = "normal"\nrel_std = 0.05\n',
         "[uncertainty]: fins.planform_area (chord and span scaled together) cannot vary together with "
         "fins.chord or fins.span"),
    case("actuator-without-actuators",
         unc("actuators.rate_limit", 'distribution = "normal"\nrel_std = 0.05\n'),
         "parameter 'actuators.rate_limit' needs an [actuators] section with its nominal value (the "
         "configuration has none: ideal actuators)"),
    case("actuator-deg-path",
         add("[actuators]\nrate_limit = 7.0\n")
         + '[uncertainty."actuators.rate_limit_deg"]\ndistribution = "normal"\nrel_std = 0.05\n',
         "unknown parameter 'actuators.rate_limit_deg' (no _deg variant: give the distribution in "
         "radians); actuator parameters are actuators.<field> (both inputs, one draw) and "
         "actuators.<input>.<field>, input in delta_c, delta_f, field in deflection_limit, rate_limit, "
         "time_constant"),
    case("actuator-unknown-input",
         add("[actuators]\nrate_limit = 7.0\n")
         + '[uncertainty."actuators.delta_x.rate_limit"]\ndistribution = "normal"\nrel_std = 0.05\n',
         "unknown parameter 'actuators.delta_x.rate_limit'; actuator parameters are actuators.<field> "
         "(both inputs, one draw) and actuators.<input>.<field>, input in delta_c, delta_f, field in "
         "deflection_limit, rate_limit, time_constant"),
    case("actuator-nominal-unset",
         add("[actuators]\nrate_limit = 7.0\n")
         + '[uncertainty."actuators.deflection_limit"]\ndistribution = "normal"\nrel_std = 0.05\n',
         "parameter 'actuators.deflection_limit' is not used by this configuration: the nominal "
         "deflection_limit of delta_c is unset (unlimited); set it in [actuators] to vary it"),
    case("actuator-no-lag",
         add("[actuators]\nrate_limit = 7.0\ntime_constant = 0.0\n")
         + '[uncertainty."actuators.delta_f.time_constant"]\ndistribution = "normal"\nrel_std = 0.05\n',
         "parameter 'actuators.delta_f.time_constant' is not used by this configuration: the nominal "
         "time_constant of delta_f is unset (0 = no lag); set it in [actuators] to vary it"),
    case("actuator-nominals-differ",
         add("[actuators.delta_c]\ndeflection_limit = 0.3\n[actuators.delta_f]\ndeflection_limit = 0.4\n")
         + '[uncertainty."actuators.deflection_limit"]\ndistribution = "normal"\nrel_std = 0.05\n',
         "parameter 'actuators.deflection_limit' draws one deflection_limit for both inputs, but their "
         "nominal values differ (0.3, 0.4); vary actuators.delta_c.deflection_limit and "
         "actuators.delta_f.deflection_limit instead"),
    case("actuator-set-twice",
         add("[actuators]\ndeflection_limit = 0.3\n")
         + '[uncertainty."actuators.deflection_limit"]\ndistribution = "normal"\nrel_std = 0.05\n'
         + '[uncertainty."actuators.delta_f.deflection_limit"]\ndistribution = "normal"\nrel_std = 0.05\n',
         "[uncertainty]: actuators.delta_f.deflection_limit and actuators.deflection_limit both set the "
         "deflection_limit of delta_f"),
    case("correlation-not-a-table", add("[uncertainty]\ncorrelation = 0.5\n"),
         "[uncertainty.correlation] needs exactly parameters = [...] and matrix = [[...], ...]"),
    case("correlation-no-matrix",
         add('[uncertainty.correlation]\nparameters = ["mass.mass", "mass.pitch_inertia"]\n'),
         "[uncertainty.correlation] needs exactly parameters = [...] and matrix = [[...], ...]"),
    case("correlation-one-parameter", corr('["mass.mass"]', "[[1.0]]"),
         "[uncertainty.correlation].parameters must list at least two parameter names"),
    case("correlation-matrix-flat", corr('["mass.mass", "mass.pitch_inertia"]', "[1.0, 0.5]"),
         "[uncertainty.correlation].matrix must be a list of rows"),
    case("correlation-not-listed", corr('["mass.mass", "fins.span"]', "[[1.0, 0.5], [0.5, 1.0]]"),
         "[uncertainty.correlation]: ['fins.span'] are not random parameters of [uncertainty]"),
    case("correlation-grid",
         corr('["mass.mass", "mass.pitch_inertia"]', "[[1.0, 0.5], [0.5, 1.0]]",
              before=unc("mass.mass", 'distribution = "grid"\nvalues = [5.0, 6.0]\n')
              + '[uncertainty."mass.pitch_inertia"]\ndistribution = "normal"\nrel_std = 0.05\n'),
         "[uncertainty.correlation]: ['mass.mass'] are not random parameters of [uncertainty]"),
    case("correlation-listed-twice", corr('["mass.mass", "mass.mass"]', "[[1.0, 0.5], [0.5, 1.0]]"),
         "[uncertainty.correlation]: a parameter is listed twice"),
    case("correlation-matrix-size", corr('["mass.mass", "mass.pitch_inertia"]', "[[1.0, 0.5]]"),
         "[uncertainty.correlation]: matrix must be 2x2 finite numbers (a row and a column per listed "
         "parameter), got ((1.0, 0.5),)"),
    case("correlation-beyond-one", corr('["mass.mass", "mass.pitch_inertia"]', "[[1.0, 1.5], [1.5, 1.0]]"),
         "[uncertainty.correlation]: matrix must be 2x2 finite numbers in [-1, 1] (correlations; positive "
         "definite), got ((1.0, 1.5), (1.5, 1.0))"),
    case("correlation-asymmetric", corr('["mass.mass", "mass.pitch_inertia"]', "[[1.0, 0.5], [0.4, 1.0]]"),
         "[uncertainty.correlation]: matrix must be symmetric with a unit diagonal"),
    case("correlation-diagonal", corr('["mass.mass", "mass.pitch_inertia"]', "[[1.0, 0.5], [0.5, 0.9]]"),
         "[uncertainty.correlation]: matrix must be symmetric with a unit diagonal"),
    case("correlation-singular", corr('["mass.mass", "mass.pitch_inertia"]', "[[1.0, 1.0], [1.0, 1.0]]"),
         "[uncertainty.correlation]: matrix must be positive definite (every correlation in (-1, 1) and "
         "consistent)"),
    case("correlation-inconsistent",
         corr('["mass.mass", "mass.pitch_inertia", "fins.span"]',
              "[[1.0, 0.9, -0.9], [0.9, 1.0, 0.9], [-0.9, 0.9, 1.0]]",
              before=TWO + '[uncertainty."fins.span"]\ndistribution = "normal"\nrel_std = 0.05\n'),
         "[uncertainty.correlation]: matrix must be positive definite (every correlation in (-1, 1) and "
         "consistent)"),
    case("montecarlo-unknown-key", add("[montecarlo]\nsamples = 100\n"),
         "unknown key(s) 'samples' in [montecarlo] (allowed: step_input, step_output, step_samples, "
         "chunk_size, analysis_states, sampler, nonlinear_t_end, nonlinear_dt, nonlinear_dt_growth, "
         "nonlinear_dt_max_factor, nonlinear_hold_steps)"),
    case("montecarlo-chunk-size", add("[montecarlo]\nchunk_size = 20000000\n"),
         "[montecarlo].chunk_size = 20000000 is beyond 10,000,000 samples per chunk: a chunk is held in "
         "memory (about 1 kB per sample); allowed: 1 to 10,000,000"),
    case("montecarlo-t-end-long", add("[montecarlo]\nnonlinear_t_end = 5000.0\n"),
         "[montecarlo].nonlinear_t_end must be in [1e-06, 3600] [s] (an hour of vehicle time per sample at "
         "most; the runs judge a transient), got 5000.0"),
    case("montecarlo-t-end-short", add("[montecarlo]\nnonlinear_t_end = 1e-7\n"),
         "[montecarlo].nonlinear_t_end must be in [1e-06, 3600] [s] (an hour of vehicle time per sample at "
         "most; the runs judge a transient), got 1e-07"),
    case("montecarlo-dt-long", add("[montecarlo]\nnonlinear_dt = 2.0\n"),
         "[montecarlo].nonlinear_dt must be in [1e-09, 1] [s] (a Runge-Kutta step between 1 ns and 1 s), "
         "got 2.0"),
    case("montecarlo-dt-growth", add("[montecarlo]\nnonlinear_dt_growth = 3.0\n"),
         "[montecarlo].nonlinear_dt_growth must be in [1, 2] [-] (each step at most twice the last keeps "
         "RK4 accurate), got 3.0"),
    case("montecarlo-dt-max-factor", add("[montecarlo]\nnonlinear_dt_max_factor = 1e7\n"),
         "[montecarlo].nonlinear_dt_max_factor must be in [1, 1e+06] [-] (the largest step over the "
         "first), got 10000000.0"),
    case("montecarlo-hold-steps", add("[montecarlo]\nnonlinear_hold_steps = 1000000000\n"),
         "[montecarlo].nonlinear_hold_steps must be in [0, 1e+08] [steps] (at most 1e8 steps of "
         "nonlinear_dt), got 1000000000"),
    case("montecarlo-step-samples", add("[montecarlo]\nstep_samples = 10000000\n"),
         "[montecarlo].step_samples must be in [16, 1e+06] [samples] (the step response of every sample is "
         "held in memory), got 10000000"),
    case("montecarlo-dt-beyond-t-end", add("[montecarlo]\nnonlinear_t_end = 0.01\nnonlinear_dt = 0.1\n"),
         "[montecarlo].nonlinear_dt must be <= nonlinear_t_end = 0.01 s and give at most 1e8 steps (>= "
         "1e-10 s), got 0.1"),
    case("montecarlo-too-many-steps", add("[montecarlo]\nnonlinear_t_end = 3600.0\nnonlinear_dt = 1e-8\n"),
         "[montecarlo].nonlinear_dt must be <= nonlinear_t_end = 3600 s and give at most 1e8 steps (>= "
         "3.6e-05 s), got 1e-08"),
]


@pytest.mark.parametrize("text, exc, message", UNCERTAINTY)
def test_uncertainty_sections(text, exc, message):
    check_refusal(lambda: loads_config(text), exc, message)


# -- files: the path in the message, and what the writer cannot write ---------------------------------

def test_load_config_names_the_file(tmp_path):
    path = tmp_path / "vehicle.toml"
    path.write_text(EXAMPLE.read_text().replace("[cavity]", "[cavity]\nrc_a = 1.0"))
    check_refusal(lambda: load_config(path), ValueError,
                  f"{path}: malformed TOML: Cannot overwrite a value (at line 35, column 13)")


def test_load_config_missing_section_names_the_file(tmp_path):
    path = tmp_path / "vehicle.toml"
    path.write_text(MINIMAL.replace("[fins]\nchord = 0.02\nspan = 0.074\ndistance = 1.2\n", ""))
    check_refusal(lambda: load_config(path), ValueError, f"{path}: missing section [fins]")


def test_load_schedule_names_the_file_and_the_missing_key(tmp_path):
    path = tmp_path / "schedule.toml"
    path.write_text('kind = "gain_schedule"\nfeedback_states = ["w", "q"]\n'
                    'speeds = [120.0]\nsigmas = [0.02]\n')
    check_refusal(lambda: load_schedule(path), ValueError,
                  f"{path}: a gain schedule needs speeds, sigmas, feedback_states and gains "
                  "(missing 'gains')")


def test_dumps_config_refuses_an_initial_offset_it_has_no_key_for():
    cfg = load_config(EXAMPLE)
    cfg = replace(cfg, simulation=SimulationSettings(initial=(("alpha", 0.1),)))
    check_refusal(lambda: dumps_config(cfg), ValueError,
                  "dumps_config: no TOML key for an initial offset of state 'alpha'")


# -- supercav.uncertainty at its module level ---------------------------------------------------------

def _paper():
    return preset("paper")


def _dk():
    return preset("dk2003")


ACTS = (Actuator(deflection_limit=0.3), Actuator(deflection_limit=0.3))


def norm(low=-math.inf, high=math.inf, loc=6.0, scale=1.0):
    return Distribution("mass.mass", "norm", (("loc", loc), ("scale", scale)), low, high)


MODULE = [
    case("grid-without-values", lambda: Distribution("mass.mass", "grid", values=()),
         '[uncertainty."mass.mass"]: a grid needs at least one finite value'),
    case("grid-nan-value", lambda: Distribution("mass.mass", "grid", values=(1.0, math.nan)),
         '[uncertainty."mass.mass"]: a grid needs at least one finite value'),
    case("constant-two-values",
         lambda: Distribution("mass.mass", "constant", (("value", 1.0), ("value", 2.0))),
         '[uncertainty."mass.mass"]: a constant needs one finite value'),
    case("constant-wrong-name", lambda: Distribution("mass.mass", "constant", (("mean", 1.0),)),
         '[uncertainty."mass.mass"]: a constant needs one finite value'),
    case("constant-inf", lambda: Distribution("mass.mass", "constant", (("value", math.inf),)),
         '[uncertainty."mass.mass"]: a constant needs one finite value'),
    case("constant-outside-bounds",
         lambda: Distribution("mass.mass", "constant", (("value", 9.0),), 0.0, 8.0),
         '[uncertainty."mass.mass"]: the value 9.0 lies outside [low, high]'),
    case("parameters-out-of-order", lambda: Distribution("mass.mass", "norm", (("scale", 1.0), ("loc", 6.0))),
         '[uncertainty."mass.mass"]: norm takes loc, scale (in that order), got scale, loc'),
    case("shape-parameter-missing",
         lambda: Distribution("mass.mass", "gamma", (("loc", 0.0), ("scale", 1.0))),
         '[uncertainty."mass.mass"]: gamma takes a, loc, scale (in that order), got loc, scale'),
    case("parameters-not-finite", lambda: norm(scale=math.inf),
         "[uncertainty.\"mass.mass\"]: parameters must be finite, got {'loc': 6.0, 'scale': inf}"),
    case("truncation-nan", lambda: norm(low=math.nan, high=7.0),
         '[uncertainty."mass.mass"]: truncation needs low < high, got low = nan, high = 7.0'),
    case("truncation-empty", lambda: norm(low=7.0, high=7.0),
         '[uncertainty."mass.mass"]: truncation needs low < high, got low = 7.0, high = 7.0'),
    case("family-unknown", lambda: Distribution("mass.mass", "gauss", (("loc", 6.0), ("scale", 1.0))),
         "unknown distribution 'gauss': a continuous family of scipy.stats (e.g. norm, lognorm, uniform, "
         "gamma, beta, weibull_min) or one of normal, truncnormal, uniform, lognormal, grid"),
    case("grid-has-no-scipy-form", lambda: Distribution("mass.mass", "grid", values=(1.0, 2.0)).frozen,
         "mass.mass: a grid has no scipy.stats distribution"),
    case("constant-has-no-scipy-form",
         lambda: Distribution("mass.mass", "constant", (("value", 1.0),)).frozen,
         "mass.mass: a constant has no scipy.stats distribution"),
    case("grid-is-not-drawn", lambda: Distribution("mass.mass", "grid", values=(1.0, 2.0)).ppf([0.5]),
         "mass.mass: a grid is not drawn"),
    case("spec-parameter-twice",
         lambda: UncertaintySpec((Distribution("mass.mass", "constant", (("value", 1.0),)),) * 2),
         "[uncertainty]: a parameter is listed twice"),
    case("check-seed-negative", lambda: check_seed(-1),
         "seed must be an integer >= 0, got -1"),
    case("check-seed-float", lambda: check_seed(1.0),
         "seed must be an integer >= 0, got 1.0"),
    case("check-seed-bool", lambda: check_seed(True),
         "seed must be an integer >= 0, got True"),
    case("check-seed-string", lambda: check_seed("7"),
         "seed must be an integer >= 0, got '7'"),
    case("sampler-unknown", lambda: sample_uniforms(1, 0, 4, 2, "halton"),
         "sampler must be one of random, sobol, lhs, got 'halton'"),
    case("sample-range-reversed", lambda: sample_uniforms(1, 5, 2, 2),
         "sample range must satisfy 0 <= start <= stop, got 5, 2"),
    case("sample-range-negative", lambda: sample_uniforms(1, -1, 2, 2),
         "sample range must satisfy 0 <= start <= stop, got -1, 2"),
    case("lhs-without-run-size", lambda: sample_uniforms(1, 0, 10, 2, "lhs"),
         "the lhs sampler needs the run size n >= stop = 10, got None"),
    case("lhs-run-size-too-small", lambda: sample_uniforms(1, 0, 10, 2, "lhs", n=5),
         "the lhs sampler needs the run size n >= stop = 10, got 5"),
    case("sample-values-seed", lambda: sample_values(UncertaintySpec(), -3, 0, 4),
         "seed must be an integer >= 0, got -3"),
    case("nominal-unknown-field", lambda: nominal_value(*_paper(), "body.diameter"),
         "unknown parameter 'body.diameter'; uncertain parameters are operating_point.speed, "
         "operating_point.sigma, cavitator.radius, cavitator.station, cavitator.drag_coefficient, "
         "body.radius, body.length, fins.chord, fins.span, fins.distance, fins.effectiveness, "
         "fins.planform_area, mass.mass, mass.pitch_inertia, mass.cg_station, water.density, "
         "water.gravity, cavity.rc_a, cavity.rc_b, cavity.l_a, cavity.l_b, cavity.x1_over_rn, "
         "actuators.[<input>.]<field>"),
    case("nominal-cavity-field-of-the-other-model", lambda: nominal_value(*_dk(), "cavity.rc_a"),
         "unknown parameter 'cavity.rc_a'; uncertain parameters are operating_point.speed, "
         "operating_point.sigma, cavitator.radius, cavitator.station, cavitator.drag_coefficient, "
         "body.radius, body.length, fins.chord, fins.span, fins.distance, fins.effectiveness, "
         "fins.planform_area, mass.mass, mass.pitch_inertia, mass.cg_station, water.density, "
         "water.gravity, cavity.half_length_a, cavity.half_length_b, cavity.neck_c, cavity.exponent, "
         "actuators.[<input>.]<field>"),
    case("nominal-planform-area-benchmark-fins", lambda: nominal_value(*_dk(), "fins.planform_area"),
         "parameter 'fins.planform_area' (chord * span of one fin) needs the 'paper' fin model with a "
         "chord and a span; this vehicle has the 'benchmark' fin model without them (the benchmark fin "
         "force scales with fins.effectiveness: vary that)"),
    case("nominal-unset", lambda: nominal_value(*_dk(), "fins.chord"),
         "parameter 'fins.chord' is not used by this vehicle (its nominal value is unset)"),
    case("nominal-actuator-without-actuators",
         lambda: nominal_value(*_paper(), "actuators.delta_c.rate_limit"),
         "parameter 'actuators.delta_c.rate_limit' needs an [actuators] section with its nominal value "
         "(the configuration has none: ideal actuators)"),
    case("actuator-target-unknown-field", lambda: actuator_target("actuators.delta_c.lag"),
         "unknown parameter 'actuators.delta_c.lag'; actuator parameters are actuators.<field> (both "
         "inputs, one draw) and actuators.<input>.<field>, input in delta_c, delta_f, field in "
         "deflection_limit, rate_limit, time_constant"),
    case("actuator-target-deg", lambda: actuator_target("actuators.delta_c.deflection_limit_deg"),
         "unknown parameter 'actuators.delta_c.deflection_limit_deg' (no _deg variant: give the "
         "distribution in radians); actuator parameters are actuators.<field> (both inputs, one draw) and "
         "actuators.<input>.<field>, input in delta_c, delta_f, field in deflection_limit, rate_limit, "
         "time_constant"),
    case("actuator-target-bare", lambda: actuator_target("actuators"),
         "unknown parameter 'actuators'; actuator parameters are actuators.<field> (both inputs, one draw) "
         "and actuators.<input>.<field>, input in delta_c, delta_f, field in deflection_limit, rate_limit, "
         "time_constant"),
    case("actuator-overrides-unknown", lambda: actuator_overrides({"actuators.speed": 1.0}),
         "unknown parameter 'actuators.speed'; actuator parameters are actuators.<field> (both inputs, one "
         "draw) and actuators.<input>.<field>, input in delta_c, delta_f, field in deflection_limit, "
         "rate_limit, time_constant"),
    case("apply-planform-area-with-chord",
         lambda: apply_values(*_paper(), {"fins.planform_area": 1e-3, "fins.chord": 0.02}),
         "fins.planform_area cannot vary together with fins.chord or fins.span"),
    case("apply-planform-area-benchmark-fins", lambda: apply_values(*_dk(), {"fins.planform_area": 1e-3}),
         "fins.planform_area needs the fin chord and span of the 'paper' fin model"),
    case("apply-planform-area-negative", lambda: apply_values(*_paper(), {"fins.planform_area": -1e-3}),
         "fins.planform_area must be > 0 [m^2], got -0.001"),
    case("apply-planform-area-batch",
         lambda: apply_values(*_paper(), {"fins.planform_area": np.array([1e-3, 0.0, 2e-3])}),
         "fins.planform_area must be > 0 [m^2], got 0.0 (sample index 1 of 3, from 0)"),
    case("apply-speed-negative", lambda: apply_values(*_paper(), {"operating_point.speed": -5.0}),
         "OperatingPoint.speed must be > 0 [m/s], got -5.0"),
    case("apply-mass-batch", lambda: apply_values(*_paper(), {"mass.mass": np.array([6.0, -1.0])}),
         "MassProperties.mass must be > 0 [kg], got -1.0 (sample index 1 of 2, from 0)"),
    case("actuator-values-without-actuators",
         lambda: check_actuator_values((), {"actuators.rate_limit": 5.0}),
         "actuators.rate_limit: the configuration has no [actuators]"),
    case("actuator-time-constant-negative",
         lambda: check_actuator_values(ACTS, {"actuators.time_constant": -0.001}),
         "actuators.time_constant must be >= 0 [s], got -0.001"),
    case("actuator-rate-limit-zero",
         lambda: check_actuator_values(ACTS, {"actuators.delta_c.rate_limit": 0.0}),
         "actuators.delta_c.rate_limit must be > 0 [rad/s], got 0.0"),
    case("actuator-deflection-batch",
         lambda: check_actuator_values(ACTS, {"actuators.deflection_limit": np.array([0.3, 0.2, -0.1])}),
         "actuators.deflection_limit must be > 0 [rad], got -0.1 (sample index 2 of 3, from 0)"),
    case("apply-actuators-nan",
         lambda: apply_actuators(ACTS, {"actuators.delta_f.deflection_limit": math.nan}),
         "actuators.delta_f.deflection_limit must be > 0 [rad], got nan"),
]


@pytest.mark.parametrize("call, exc, message", MODULE)
def test_uncertainty_module(call, exc, message):
    check_refusal(call, exc, message)


def test_a_surface_value_replaces_the_common_one_in_either_unit():
    # [actuators] rate_limit (rad/s) for both surfaces, [actuators.delta_f] rate_limit_deg (deg/s) for the fins:
    # the fins' own value replaces the common one (it was refused as "both given" in [actuators.delta_f])
    cfg = loads_config(add("[actuators]\nrate_limit = 5.0\ndeflection_limit_deg = 20.0\n"
                           "[actuators.delta_f]\nrate_limit_deg = 180.0\n"))
    cav, fin = cfg.actuators
    assert cav.rate_limit == 5.0 and fin.rate_limit == pytest.approx(math.pi)
    assert cav.deflection_limit == fin.deflection_limit == pytest.approx(math.radians(20.0))
