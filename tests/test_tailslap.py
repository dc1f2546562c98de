"""Tail slap on examples/dk2003.toml: the envelope period beside the slaps per wall episode (issue 12).

Regression, not validation: the benchmark is a reconstruction and the controller this package's own; no
published value is reproduced (docs/benchmark.md).
"""

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from supercav.io.config import load_config
from supercav.io.report_simulate import simulation_markdown, simulation_results
from supercav.jobs.simulate import run_simulation
from supercav.simulate.closedloop import tail_slaps

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dk2003.toml"


def _job(**components):
    cfg = load_config(EXAMPLE)
    v = cfg.vehicle
    if components:
        v = dataclasses.replace(v, components=dataclasses.replace(v.components, **components))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_simulation(v, cfg.op, cfg.design, cfg.simulation, cfg.actuators)


@pytest.fixture(scope="module")
def example():
    return _job()


def test_envelope_period_and_slaps_per_episode(example):
    c = example.limit_cycle.cycle
    assert c is not None, example.limit_cycle.reason
    assert c.period == pytest.approx(1.719, rel=1e-3)  # the slow envelope
    s = c.slaps
    assert s.slaps_range == (9, 9) and s.n_episodes >= 8
    assert s.slap_frequency == pytest.approx(24.5, abs=0.1)
    assert s.contact_duration[0] > 0.02 and s.contact_duration[2] < 0.031
    assert set(s.walls) == {-1, 1} and all(a != b for a, b in zip(s.walls, s.walls[1:]))  # alternate walls


def test_report_states_slaps_transit_time_and_provenance(example):
    res = simulation_results(example)
    sl = res["limit_cycle"]["slaps"]
    assert sl["transit_time_s"] == pytest.approx(1.8 / 75.0, rel=1e-12)  # L_t / V
    assert sl["slap_interval_s"] == pytest.approx(0.0408, abs=5e-4)
    assert 1.5 < sl["slap_interval_over_transit"] < 2.0
    text = simulation_markdown(example, res)
    assert "envelope period 1.719 s" in text and "slaps 9 times" in text and "24.5 Hz" in text
    assert "edge of its validity" in text
    assert "no published value is reproduced" in text
    assert "ventilated cavity" in text and res["cavity"]["ventilated"]


def test_with_cavity_memory_fewer_slower_slaps():
    c = _job(cavity_memory=True).limit_cycle.cycle
    assert c.period == pytest.approx(1.72, rel=0.01)  # docs/benchmark.md: the envelope nearly unchanged
    assert c.slaps.slaps_range == (5, 5)
    assert c.slaps.slap_frequency == pytest.approx(13.8, abs=0.1)


def test_without_the_heave_term_the_example_controller_is_stable():
    job = _job(cavitator="linear-v2")
    assert np.all(job.controller.poles.real < 0)
    assert job.limit_cycle.cycle is None and "decaying" in job.limit_cycle.reason
    assert len(job.result.events.get("switching", ())) == 0  # the tail never reaches the wall
    assert np.all(job.result.outputs["planing_force_N"] == 0.0)


def test_tail_slaps_groups_contacts_by_wall_and_gap():
    t = np.linspace(0.0, 10.0, 10001)
    f = np.zeros_like(t)
    for start, sign in ((1.0, 1), (1.1, 1), (1.2, 1), (3.0, -1), (3.1, -1), (6.0, 1)):
        f[(t >= start) & (t < start + 0.05)] = sign * 10.0
    s = tail_slaps(t, f, (), 0.5, 9.0, period=4.0)
    assert (s.n_episodes, s.slaps_range, s.walls) == (3, (1, 3), (1, -1, 1))
    assert s.slap_frequency == pytest.approx(np.mean([2 / 0.2, 1 / 0.1]), rel=1e-6)
    assert s.contact_duration[1] == pytest.approx(0.05, abs=2e-3)
    assert tail_slaps(t, f, (), 4.0, 5.0, period=4.0) is None
