"""Control-surface forces, [Cao2011, eqs. 1-3, 6-9]."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from supercav.hydro.surface import SurfaceReading, surface_force

RHO, S, C = 1000.0, 1.2e-3, 0.82 * 1.02
READINGS = [
    SurfaceReading(),
    SurfaceReading(lift_sign=-1),
    SurfaceReading(lift_sign=-1, deflection_sign=-1),
    SurfaceReading(resolution_factor=1),
    SurfaceReading(incidence_factor=2),
    SurfaceReading(lift_sign=-1, drag_sign=-1, resolution_factor=1),
]


def test_eq3_body_frame_by_hand():
    # u_l = 120, w_l = 3 (alpha = atan(3/120)), delta = 0.05, reading "-L cos - D sin" in the body frame
    u, w, d = 120.0, 3.0, 0.05
    a = math.atan2(w, u)
    e = a + d
    q = 0.5 * RHO * (u * u + w * w)
    L = q * S * C * math.cos(e) * math.sin(e)  # eq. (1)-(2)
    D = q * S * C * math.cos(e) ** 2
    f = surface_force(u, w, d, S, C, RHO, SurfaceReading())
    assert f.fz == pytest.approx(-L * math.cos(a) - D * math.sin(a), rel=1e-12)  # closed form
    assert f.fx == pytest.approx(L * math.sin(a) - D * math.cos(a), rel=1e-12)  # closed form
    assert f.lift == pytest.approx(L, rel=1e-12) and f.drag == pytest.approx(D, rel=1e-12)


def test_eq9_lift_sign_is_disk_normal_force():
    # +L cos(alpha) - D sin(alpha) = q S C cos(eps) sin(delta): the force of a disk turned by delta
    u, w, d = 100.0, -2.0, 0.2
    f = surface_force(u, w, d, S, C, RHO, SurfaceReading(lift_sign=-1))
    a = math.atan2(w, u)
    q = 0.5 * RHO * (u * u + w * w)
    assert f.fz == pytest.approx(q * S * C * math.cos(a + d) * math.sin(d), rel=1e-12)  # trig identity


def test_printed_eq3_in_deflected_frame_has_no_deflection_authority_at_zero_flow_angle():
    # literal (3) with alpha the local flow angle: F_z = -qSC cos(a+d) sin(2a), zero at a = 0 for any d;
    # this is why that reading admits no level-flight trim
    for d in (0.0, 0.1, -0.3):
        f = surface_force(100.0, 0.0, d, S, C, RHO, SurfaceReading(resolution_factor=1))
        assert abs(f.fz) <= 1e-12 * 0.5 * RHO * 1e4 * S * C  # rounding of the trig products


def test_zero_incidence_gives_zero_normal_force_and_pure_drag():
    for r in READINGS:
        f = surface_force(80.0, 0.0, 0.0, S, C, RHO, r)
        assert f.fz == pytest.approx(0.0, abs=1e-12)  # exact: sin(0) terms
        assert abs(f.fx) == pytest.approx(0.5 * RHO * 80.0**2 * S * C, rel=1e-12)


def test_deflection_sign_mirrors_the_force():
    for r in READINGS:
        f1 = surface_force(90.0, 0.0, 0.07, S, C, RHO, r)
        f2 = surface_force(90.0, 0.0, -0.07, S, C, RHO, r)
        assert f1.fz == pytest.approx(-f2.fz, rel=1e-12, abs=1e-12)  # symmetry in delta at alpha = 0
        m = surface_force(90.0, 0.0, -0.07, S, C, RHO, r.with_deflection_sign(-r.deflection_sign))
        assert m.fz == pytest.approx(f1.fz, rel=1e-12, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(u=st.floats(50, 200), w=st.floats(-10, 10), d=st.floats(-0.5, 0.5), k=st.integers(0, len(READINGS) - 1))
def test_partials_match_central_differences(u, w, d, k):
    r = READINGS[k]
    f = surface_force(u, w, d, S, C, RHO, r)
    for i, h in enumerate((1e-4 * u, 1e-4 * u, 1e-5)):
        args_p = [u, w, d]
        args_m = [u, w, d]
        args_p[i] += h
        args_m[i] -= h
        fp = surface_force(*args_p, S, C, RHO, r)
        fm = surface_force(*args_m, S, C, RHO, r)
        scale = 0.5 * RHO * u * u * S * C
        # central differences: truncation ~ h^2 f''' ~ 1e-8 of the force scale per unit step
        assert f.dfz[i] == pytest.approx((fp.fz - fm.fz) / (2 * h), abs=1e-6 * scale / (u if i < 2 else 1))
        assert f.dfx[i] == pytest.approx((fp.fx - fm.fx) / (2 * h), abs=1e-6 * scale / (u if i < 2 else 1))


def test_self_consistency_flag_and_validation():
    assert SurfaceReading().self_consistent
    assert SurfaceReading(lift_sign=-1, deflection_sign=-1).self_consistent
    assert not SurfaceReading(resolution_factor=1).self_consistent
    assert not SurfaceReading(incidence_factor=2).self_consistent
    assert not SurfaceReading(drag_sign=-1).self_consistent
    with pytest.raises(ValueError, match="lift_sign"):
        SurfaceReading(lift_sign=0)
    with pytest.raises(ValueError, match="incidence_factor"):
        SurfaceReading(incidence_factor=3)
    assert np.all(np.isfinite(surface_force(100, 1, 0.1, S, C, RHO, SurfaceReading()).dfz))


@pytest.mark.parametrize("field, bad, message", [
    ("lift_sign", 0, r"^SurfaceReading\.lift_sign must be \+1 or -1, got 0$"),
    ("deflection_sign", 2, r"^SurfaceReading\.deflection_sign must be \+1 or -1, got 2$"),
    ("drag_sign", True, r"^SurfaceReading\.drag_sign must be \+1 or -1, got True$"),
    ("incidence_factor", 3, r"^SurfaceReading\.incidence_factor must be 1 or 2, got 3$"),
    ("resolution_factor", 2, r"^SurfaceReading\.resolution_factor must be 0 or 1, got 2$"),
])
def test_a_bad_reading_is_refused_with_its_field_named(field, bad, message):
    # the one-line error names the class, the field and the value (the command line prints it as it is)
    with pytest.raises(ValueError, match=message):
        SurfaceReading(**{field: bad})
