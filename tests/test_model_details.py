"""Details of the model's building blocks that no other fast test pins down, each against an independent
reference (a closed form or scipy):

- the incidence reported by the linearised surface force of the benchmark: the local flow angle
  ``atan2(w_l, u_l)`` plus the signed deflection, for one surface and for arrays over samples;
- the quantile of a continuous (possibly truncated) parameter distribution, against scipy's ``ppf``,
  and the lag floor of the Monte Carlo problem read from it for an unbounded time constant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from supercav.hydro.surface import linear_surface_force
from supercav.montecarlo.problem import LAG_FLOOR_FRACTION, LAG_QUANTILE, lag_floor
from supercav.uncertainty.distributions import Distribution


@pytest.mark.parametrize("sign", [1, -1])
def test_linear_surface_incidence_is_the_flow_angle_plus_the_signed_deflection(sign):
    # one surface at u = 75 m/s, w = 3 m/s, delta = 0.02 rad: alpha = atan2(3, 75) = 0.03998 rad
    f = linear_surface_force(75.0, 3.0, 0.02, 1e-3, 0.8446, 1000.0, deflection_sign=sign)
    assert f.alpha == math.atan2(3.0, 75.0)
    assert f.incidence == pytest.approx(math.atan2(3.0, 75.0) + sign * 0.02, rel=1e-15, abs=0.0)
    # arrays over samples: element by element
    u, w, d = np.array([75.0, 60.0]), np.array([3.0, -1.0]), np.array([0.02, 0.01])
    fa = linear_surface_force(u, w, d, 1e-3, 0.8446, 1000.0, deflection_sign=sign)
    assert np.allclose(fa.incidence, np.arctan2(w, u) + sign * d, rtol=1e-15, atol=0.0)


def test_quantile_of_continuous_distributions_is_scipys_ppf():
    speed = Distribution("operating_point.speed", "norm", (("loc", 75.0), ("scale", 2.0)))
    # the normal quantile loc + scale * Phi^-1(q) (scipy: 1.959963984540054 at q = 0.975)
    assert speed.quantile(0.975) == pytest.approx(75.0 + 2.0 * stats.norm.ppf(0.975), rel=1e-14, abs=0.0)
    assert speed.quantile(0.5) == 75.0
    shape = Distribution("mass.mass", "gamma", (("a", 3.0), ("loc", 0.0), ("scale", 2.0)))
    assert shape.quantile(0.1) == pytest.approx(stats.gamma.ppf(0.1, 3.0, scale=2.0), rel=1e-12, abs=0.0)
    # truncated to [70, inf): the quantile of the normal restricted to the interval (scipy's truncnorm)
    cut = Distribution("operating_point.speed", "norm", (("loc", 75.0), ("scale", 2.0)), low=70.0)
    ref = stats.truncnorm.ppf(0.25, (70.0 - 75.0) / 2.0, math.inf, loc=75.0, scale=2.0)
    assert cut.quantile(0.25) == pytest.approx(ref, rel=1e-12, abs=0.0)


def test_lag_floor_of_an_unbounded_time_constant_is_its_low_quantile():
    # a normal time constant has no lower end: the floor is its LAG_QUANTILE quantile (here 4 ms - 3.09 *
    # 0.2 ms = 3.38 ms), above LAG_FLOOR_FRACTION of the nominal value
    tau = Distribution("actuators.time_constant", "norm", (("loc", 0.004), ("scale", 0.0002)))
    expected = 0.004 + 0.0002 * stats.norm.ppf(LAG_QUANTILE)
    assert expected > LAG_FLOOR_FRACTION * 0.004
    assert lag_floor(tau, 0.004) == pytest.approx(expected, rel=1e-13, abs=0.0)


def test_rhs_refuses_states_and_inputs_of_other_shapes():
    """The right-hand side (the solver contract, called by solve_ivp and the integrator) names the expected shapes
    instead of failing inside the unpacking with an IndexError."""
    import numpy as np

    from supercav.eom import PitchModel
    from supercav.vehicle import preset

    m = PitchModel(*preset("paper"))
    want = "expected x of shape (5,) or (N, 5) and u of shape (2,) or (N, 2), got "
    for x, u, got in ((np.zeros(3), np.zeros(2), "(3,), (2,)"), (np.zeros((1, 1, 5)), np.zeros(2), "(1, 1, 5), (2,)"),
                      (np.zeros(5), np.zeros(3), "(5,), (3,)")):
        with pytest.raises(ValueError) as err:
            m.rhs(0.0, x, u)
        assert str(err.value) == want + got
    # the documented shapes give the same rates, one state as a row of one
    x = m.trim_state(0.3)
    assert np.array_equal(m.rhs(0.0, x[None, :], np.zeros((1, 2)))[0], m.rhs(0.0, x, np.zeros(2)))
