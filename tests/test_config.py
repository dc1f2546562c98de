"""TOML configuration: strict keys, _deg suffixes, round trip, the shipped example."""

import math
from pathlib import Path

import pytest

from helpers import MINIMAL_VEHICLE
from supercav.control.design import DesignSpec
from supercav.io.config import dumps_config, load_config, loads_config
from supercav.jobs.montecarlo import nominal_controller
from supercav.jobs.spec import AnalysisSpec, Config

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
EXAMPLE = EXAMPLES / "paper.toml"


def test_example_equals_the_preset(paper):
    cfg = load_config(EXAMPLE)
    assert cfg.vehicle == paper[0]
    assert cfg.op == paper[1]
    assert cfg.analysis.step == pytest.approx(math.radians(1.0), rel=1e-15)


def test_round_trip(paper):
    cfg = Config(*paper, DesignSpec(poles=(-3 + 4j, -3 - 4j)), AnalysisSpec(open_loop_t_end=0.5))
    assert loads_config(dumps_config(cfg)) == cfg
    cfg2 = Config(*paper, DesignSpec(natural_frequency=800.0, damping=0.5), AnalysisSpec(closed_loop_t_end=0.02))
    assert loads_config(dumps_config(cfg2)) == cfg2


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_round_trip_of_every_example(path):
    cfg = load_config(path)
    text = dumps_config(cfg)
    assert loads_config(text, base_dir=path.parent) == cfg  # every section, to the bit
    assert dumps_config(loads_config(text)) == text  # and the text is stable


MINIMAL = MINIMAL_VEHICLE + """[open_loop]
step_deg = 2.0
"""


def test_minimal_config_with_density_ratio():
    cfg = loads_config(MINIMAL)
    assert cfg.vehicle.mass.cg_station == pytest.approx(17 * 1.8 / 28, rel=1e-12)
    assert cfg.analysis.step == pytest.approx(math.radians(2.0), rel=1e-15)  # _deg converted at the edge
    p = cfg.design.resolve_poles([82.0, -373.0])
    assert abs(p[0]) == pytest.approx(2 * 373.0, rel=1e-12)  # default: 2 x largest |eig|, damping 0.7


@pytest.mark.parametrize("text, match", [
    (MINIMAL + "\n[fins2]\nx = 1\n", "unknown key.*'fins2'"),
    (MINIMAL.replace("chord = 0.02", "chord = 0.02\nwidth = 3"), r"unknown key\(s\) 'width' in \[fins\]"),
    (MINIMAL.replace("[body]\nradius = 0.05808\n", "[body]\n"), r"\[body\] is missing key\(s\): radius"),
    (MINIMAL.replace("[cavitator]\nradius = 0.0191\n", ""), r"missing section \[cavitator\]"),
    (MINIMAL + "[design]\npoles = [[1, 2, 3]]\n", "poles must be a list"),
    (MINIMAL.replace("sigma = 0.02", "sigma = 0.0"), "sigma must be > 0"),
    (MINIMAL.replace("sigma = 0.02", "sigma = nan"), "sigma must be finite"),
    (MINIMAL.replace("speed = 124.0", "speed = inf"), "speed must be finite"),
    (MINIMAL.replace("speed = 124.0", 'speed = "fast"'), "must be a number"),
    (MINIMAL.replace("radius = 0.0191", "radius = 0.06"), "smaller than the body radius"),
    (MINIMAL.replace("[body]\nradius = 0.05808", "[body]\nradius = -0.05"), "Body.radius must be > 0"),
    (MINIMAL + "[mass]\n", "malformed TOML"),
    ("this is = = not toml", "malformed TOML"),
    (MINIMAL.replace("density_ratio = 2.0", "density_ratio = 2.0\nmass = 3.0"), "either density_ratio"),
])
def test_bad_configs_name_the_problem(text, match):
    with pytest.raises(ValueError, match=match):
        loads_config(text)


def test_missing_file():
    with pytest.raises(ValueError, match="cannot read configuration"):
        load_config("/nonexistent/vehicle.toml")


def test_requested_poles_make_placement_the_default_design():
    # [design] poles are a placement design for every command unless [simulation] controller says otherwise
    poles = "[design]\npoles = [[-700.0, 300.0], [-700.0, -300.0]]\n"
    assert loads_config(MINIMAL).design.controller == "lqr"
    assert loads_config(MINIMAL + poles).design.controller == "place"
    assert loads_config(MINIMAL + "[design]\nnatural_frequency = 500.0\n").design.controller == "place"
    assert loads_config(MINIMAL + poles + '[simulation]\ncontroller = "lqr"\n').design.controller == "lqr"


def test_monte_carlo_refuses_poles_of_the_wrong_count():
    cfg = loads_config(MINIMAL + "[design]\npoles = [[-700.0, 0.0], [-800.0, 0.0], [-900.0, 0.0]]\n")
    with pytest.raises(ValueError, match="3 given for 2 feedback states"):
        nominal_controller(cfg)
