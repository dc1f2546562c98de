"""Details of the configuration reader and of the uncertainty specs that no other fast test pins down, each
against the exact text a user reads:

- :func:`supercav.io.config.load_controller_data` naming "the controller file" when it cannot read it;
- the refusal of an unknown key in a scipy-family ``[uncertainty]`` table, listing the allowed keys;
- :func:`supercav.uncertainty.nominal_value` of an ``actuators.*`` parameter without ``[actuators]``.
"""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest

from supercav.io.config import load_controller_data
from supercav.io.config_uncertainty import parse_uncertainty
from supercav.uncertainty import nominal_value
from supercav.vehicle import preset


def test_unreadable_controller_file_is_named(tmp_path):
    path = tmp_path / "missing.toml"
    with pytest.raises(ValueError) as err:
        load_controller_data(path)
    # read_text's message: "cannot read <what> <path!r>: <strerror>", with what = "the controller file"
    assert str(err.value) == f"cannot read the controller file {str(path)!r}: {os.strerror(errno.ENOENT)}"


def test_unknown_key_of_a_scipy_family_lists_the_allowed_keys():
    v, op = preset("paper")
    with pytest.raises(ValueError) as err:
        parse_uncertainty({"mass.mass": {"distribution": "gamma", "a": 2.0, "bogus": 1.0}}, v, op)
    # scipy.stats.gamma has the one shape parameter "a", then loc and scale; the bounds low and high follow
    assert str(err.value) == ("unknown key(s) 'bogus' in [uncertainty.\"mass.mass\"] "
                              "(allowed for gamma: a, loc, scale, low, high)")


def test_actuator_parameter_without_actuators_is_refused():
    v, op = preset("paper")
    with pytest.raises(ValueError) as err:
        nominal_value(v, op, "actuators.deflection_limit", ())
    assert str(err.value) == ("parameter 'actuators.deflection_limit' needs an [actuators] section with its "
                              "nominal value (the configuration has none: ideal actuators)")


def test_a_collected_singular_trim_reason_holds_the_values_it_failed_at():
    # Collected reasons are formatted after the loop; the unknowns at the failure are (0, 0), the start of the
    # iteration (delta_c free, w free at zero deflection of the fins), exactly as the raised message says
    import dataclasses

    from supercav._validate import collecting
    from supercav.eom import PitchModel
    from supercav.trimming import trim
    from supercav.vehicle import preset

    v, op = preset("paper")
    nofin = dataclasses.replace(v, fins=dataclasses.replace(v.fins, effectiveness=1e-300))
    kw = {"free": ("delta_c", "w"), "inputs": (None, 0.0)}
    with pytest.raises(ValueError) as err:
        trim(PitchModel(nofin, op), **kw)
    raised = str(err.value)
    with collecting() as col:
        trim(PitchModel(nofin, dataclasses.replace(op, speed=np.array([124.0]))), **kw)
    collected = col.reasons(1).tolist()[0]
    assert "{'delta_c': 0.0, 'w': 0.0} (singular Jacobian)" in raised
    assert collected == raised
