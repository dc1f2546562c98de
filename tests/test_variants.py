"""Readings of their own (issue 12): the physical disk cavitator, and the benchmark without the w/V heave term."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from supercav.eom import PitchModel
from supercav.hydro.surface import DISK_CAVITATOR_READING, FIN_READING, surface_force
from supercav.io.config import dumps_config, load_config, loads_config
from supercav.jobs.identify import matrices_at
from supercav.jobs.reproduce import surface_laws
from supercav.jobs.simulate import variant_check
from supercav.linearization import linearize
from supercav.trimming import trim
from supercav.vehicle import preset

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_disk_force_is_normal_to_the_face():
    # a flat disk carries pressure only: no force across the body axis at zero deflection, whatever the incidence
    for w in (-5.0, 0.0, 3.0):
        f = surface_force(100.0, w, 0.0, 1e-3, 0.8364, 1000.0, DISK_CAVITATOR_READING)
        assert f.fz == pytest.approx(0.0, abs=1e-12)
    # with deflection the force stays along the turned normal (backward and up): F_z / F_x = tan(delta)
    d = 0.1
    f = surface_force(100.0, 2.0, d, 1e-3, 0.8364, 1000.0, DISK_CAVITATOR_READING)
    assert f.fz / f.fx == pytest.approx(np.tan(d), rel=1e-12)
    assert f.fz < 0  # a positive delta_c gives an upward force
    # the same law as the fins
    g = surface_force(100.0, 2.0, d, 1e-3, 0.8364, 1000.0, FIN_READING)
    assert (f.fx, f.fz) == (g.fx, g.fz)


def test_paper_open_loop_under_the_disk_cavitator(paper):
    laws = surface_laws(*paper)
    ev = np.sort_complex(laws.disk_eigenvalues)
    # regression of the computation (issue 12 states about +-0.38j): a lightly damped pair instead of +82.4, -373.5
    assert np.all(np.abs(ev.real) < 1e-3)
    assert np.abs(ev.imag) == pytest.approx([0.380, 0.380], abs=2e-3)
    assert laws.disk_A[0, 1] == pytest.approx(paper[1].speed, rel=1e-5)  # only the kinematic u0 q term is left
    assert np.allclose(laws.disk_A_zero, [[0.0, paper[1].speed], [0.0, 0.0]], atol=1e-9)
    assert np.sort(laws.paper_eigenvalues.real) == pytest.approx([-373.47, 82.36], abs=0.02)
    # the fins' drag, C = 0.82 (1 + 0.02) on their immersed area, is about a third of the trim thrust
    assert laws.fin_coefficient == pytest.approx(0.8364, rel=1e-12)
    assert laws.fin_drag_share == pytest.approx(0.34, abs=0.005)


def test_disk_reading_by_name_in_the_configuration(tmp_path):
    text = (EXAMPLES / "paper.toml").read_text().replace(
        "[readings.cavitator]\nlift_sign = 1\ndeflection_sign = 1\n", '[readings.cavitator]\nname = "disk"\n')
    cfg = loads_config(text)
    assert cfg.vehicle.cavitator_reading == DISK_CAVITATOR_READING
    assert loads_config(dumps_config(cfg)) == cfg  # round trip keeps the name
    assert 'name = "disk"' in dumps_config(cfg)
    with pytest.raises(ValueError, match="name must be one of"):
        loads_config(text.replace('name = "disk"', 'name = "cone"'))
    A, _ = matrices_at(cfg.vehicle, cfg.op, "trim")
    assert np.all(np.abs(np.linalg.eigvals(A).real) < 1e-3)


def _dk(cavitator):
    v, op = preset("dk2003")
    return dataclasses.replace(v, components=dataclasses.replace(v.components, cavitator=cavitator)), op


@pytest.mark.parametrize("cavitator, expected", [
    # with the body-axis heave term -qSC w/V (V1, the reconstruction kept): one unstable real pole
    ("linear", [-31.20, 0.0, 0.0, 15.55]),
    # without it (V2): a stable oscillatory pair
    ("linear-v2", [complex(-1.55, -15.52), 0.0, 0.0, complex(-1.55, 15.52)]),
])
def test_benchmark_open_loop_with_and_without_the_heave_term(cavitator, expected):
    lm = linearize(trim(PitchModel(*_dk(cavitator))))
    ev = np.sort_complex(np.linalg.eigvals(lm.A))
    # issue 12 prints two decimals: half a unit of the second decimal
    assert np.max(np.abs(ev - np.sort_complex(np.array(expected, dtype=complex)))) < 0.005 + 1e-9


def test_v2_drops_only_the_cavitators_incidence_term():
    m1, m2 = PitchModel(*_dk("linear")), PitchModel(*_dk("linear-v2"))
    x = m1.pack(w=0.3, q=0.2)
    u = np.array([0.01, 0.02])
    e1, e2 = m1.evaluate(x, u), m2.evaluate(x, u)
    assert e1.fins.fz == e2.fins.fz  # the fins keep theirs
    w_c = 0.3  # the state w is the heave velocity at the cavitator (reference = "cavitator")
    h = 0.5 * 1000.0 * m1.cavitator_area * m1.coefficient
    assert e1.cavitator.fz - e2.cavitator.fz == pytest.approx(-h * 75.0 * w_c, rel=1e-12)
    A1, _ = m1.jacobian(x, u)
    A2, _ = m2.jacobian(x, u)
    n1 = np.empty_like(A2)
    for i in range(4):  # the analytic Jacobian of V2 against central differences
        e = np.zeros(4)
        e[i] = 1e-6
        n1[:, i] = (m2.rhs(0, x + e, u) - m2.rhs(0, x - e, u)) / 2e-6
    assert np.allclose(A2, n1, rtol=1e-6, atol=1e-6)
    assert not np.allclose(A1, A2)


def test_linear_v2_in_the_configuration():
    text = (EXAMPLES / "dk2003.toml").read_text().replace('cavitator = "linear"', 'cavitator = "linear-v2"')
    cfg = loads_config(text)
    assert cfg.vehicle.components.cavitator == "linear-v2"
    assert loads_config(dumps_config(cfg)) == cfg
    assert load_config(EXAMPLES / "dk2003.toml").vehicle.components.cavitator == "linear"


def test_simulate_job_states_the_other_cavitator_reading():
    # docs/benchmark.md, the V1/V2 table: the example's gain on V2, linear closed loop (two decimals as printed there)
    cfg = load_config(EXAMPLES / "dk2003.toml")
    K = np.array(cfg.design.gain, dtype=float)
    v = variant_check(cfg.vehicle, cfg.op, K)
    assert (v.reading, v.other) == ("linear", "linear-v2") and v.stable
    expected = np.sort_complex(np.array([-144.7, -8.64, complex(-0.103, -2.435), complex(-0.103, 2.435)]))
    assert np.allclose(np.sort_complex(v.closed_loop), expected, rtol=0, atol=0.05)
    back = variant_check(dataclasses.replace(cfg.vehicle, components=dataclasses.replace(
        cfg.vehicle.components, cavitator="linear-v2")), cfg.op, K)
    assert back.other == "linear" and not back.stable
    assert np.sort(back.open_loop.real)[-1] == pytest.approx(15.55, abs=0.005)
    assert variant_check(*preset("paper"), np.zeros((2, 4))) is None
