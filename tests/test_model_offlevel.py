"""The model away from level flight: the analytic Jacobian, the trim and the planing partials
checked at states where the terms they test do not vanish.

Every check here was once passed by a wrong model because the comparison ran at ``w = 0,
theta = 0`` (where ``sin theta``, ``w sin theta`` and the planing force vanish) or only on the
constant-speed benchmark (where the speed derivatives of the planing force never enter).  The
points are drawn by hypothesis (bounded number of examples, derandomized) over every
composition of the model: exact and small-angle kinematics, dynamic and constant speed, the
CG or the cavitator as reference point, the paper's, the linear and the V2 cavitator, in and
out of planing contact on both walls, and with cavity memory.

The reference is a central difference of the right-hand side at two steps, ``h`` and ``h/2``:
their difference estimates the truncation error of the finer one (Richardson: the error of
``D(h/2)`` is about a third of ``|D(h) - D(h/2)|``), and the rounding error is about
``eps |f| / h``.  The tolerance is a small multiple of both, so it follows from the step rather
than being chosen to pass.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from supercav.eom import PitchModel
from supercav.hydro.planing import planing_force
from supercav.trimming import trim
from supercav.vehicle import preset

EPS = np.finfo(float).eps
SETTINGS = settings(max_examples=25, derandomize=True, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def _variant(name, **components):
    v, op = preset(name)
    return PitchModel(dataclasses.replace(v, components=dataclasses.replace(v.components, **components)), op)


#: Every composition the presets admit (the paper's vehicle planes on its wide cavity beyond
#: |w_c| = 4.5 m/s; the benchmark's beyond 1.64 m/s).
VARIANTS = {
    "paper": dict(name="paper"),
    "paper small-angle": dict(name="paper", kinematics="small-angle"),
    "paper constant speed": dict(name="paper", speed="constant"),
    "paper about the cavitator": dict(name="paper", reference="cavitator"),
    "paper with planing": dict(name="paper", planing="benchmark"),
    "paper constant speed, planing, small-angle": dict(name="paper", planing="benchmark", speed="constant",
                                                       kinematics="small-angle"),
    "dk2003": dict(name="dk2003"),
    "dk2003 exact": dict(name="dk2003", kinematics="exact"),
    "dk2003 dynamic speed": dict(name="dk2003", speed="dynamic"),
    "dk2003 dynamic speed, exact": dict(name="dk2003", speed="dynamic", kinematics="exact"),
    "dk2003 about the CG, dynamic, exact": dict(name="dk2003", speed="dynamic", kinematics="exact",
                                                reference="cg"),
    "dk2003 linear-v2": dict(name="dk2003", cavitator="linear-v2", speed="dynamic"),
}


def _model(key):
    spec = dict(VARIANTS[key])
    return _variant(spec.pop("name"), **spec)


def _clearance_wc(model):
    """|w_c| [m/s] at which the transom touches the wall (memoryless cavity)."""
    v = model.vehicle
    return (model.cavity_radius_transom - v.body.radius) * model.op.speed / v.transom_distance


def _scales(model):
    """Typical size of each state [its units] for the difference steps."""
    u0 = float(model.op.speed)
    typical = {"u": u0, "w": 0.01 * u0, "q": 1.0, "theta": 1.0, "z": 1.0}
    return np.array([typical[s] for s in model.state_names])


def _central(f, x0, scales, h_rel):
    cols = []
    for j in range(x0.size):
        h = h_rel * scales[j]
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        cols.append((f(xp) - f(xm)) / (2.0 * h))
    return np.stack(cols, axis=-1)


def _check_derivative(f, x0, scales, analytic, label):
    """``analytic`` against central differences of ``f`` at ``x0`` within the step-derived tolerance."""
    h_rel = EPS ** (1.0 / 3.0)
    d1 = _central(f, x0, scales, h_rel)
    d2 = _central(f, x0, scales, h_rel / 2.0)
    f0 = np.abs(f(x0))
    # truncation: |D(h) - D(h/2)| (three times the error of D(h/2)); rounding: eps |f| / h per column, and
    # 1e-7 of the entry for the rounding of force sums (forces of kN cancel to the net rates)
    rounding = 64.0 * EPS * (f0[:, None] + 1.0) / (h_rel * scales[None, :])
    tol = np.abs(d1 - d2) + rounding + 1e-7 * np.abs(analytic) + 1e-12 * np.max(np.abs(analytic))
    err = np.abs(analytic - d2)
    bad = err > tol
    assert not bad.any(), (f"{label}: analytic and central-difference partials differ at entries "
                           f"{np.argwhere(bad).tolist()}: analytic {analytic[bad]}, numeric {d2[bad]}, "
                           f"tolerance {tol[bad]}")


def _draw_state(model, data, contact):
    """A state well away from level flight, with the cavitator's heave velocity inside the clearance
    (contact = None), or beyond it on the lower (+1) or upper (-1) wall."""
    u0 = float(model.op.speed)
    frac = lambda lo, hi: data.draw(st.floats(lo, hi, allow_nan=False))  # noqa: E731
    q = frac(-3.0, 3.0)
    theta = frac(-0.5, 0.5)
    z = frac(-5.0, 5.0)
    u = u0 * frac(0.9, 1.1) if model.dynamic_speed else u0
    cl = _clearance_wc(model) * u / u0
    if contact is None:
        wc = cl * frac(-0.9, 0.9) if model.planing else frac(-0.03, 0.03) * u0
    else:
        wc = contact * cl * frac(1.05, 1.8)
    # w is the reference point's heave velocity: w_c = w + q (x_ref - x_c)
    w = wc - q * (float(model.x_ref) - float(model.x_c))
    x = model.pack(u=u, w=w, q=q, theta=theta, z=z).astype(float)
    delta = np.array([frac(-0.2, 0.2), frac(-0.2, 0.2)])
    if model.planing:
        h = float(model.switching(x))
        # keep the difference steps off the contact kink (h' changes by about 1e-3 over a step)
        assume(abs(h) > 1e-3)
        assert (h > 0) == (contact is not None)
    return x, delta


def _jacobian_case(key, data, contact):
    model = _model(key)
    if contact is not None and not model.planing:
        pytest.skip("no planing model")
    # a thrust that does not vanish, so the axial row sees it (the trim would set one)
    model = model.with_thrust(150.0) if model.dynamic_speed else model
    x, u = _draw_state(model, data, contact)
    A, B = model.jacobian(x, u)
    scales = _scales(model)
    _check_derivative(lambda xx: model.rhs(0.0, xx, u), x, scales, A, f"{key} A at x={x}, u={u}")
    _check_derivative(lambda uu: model.rhs(0.0, x, uu), u, np.ones(2), B, f"{key} B at x={x}, u={u}")
    return model, x, u, A, B


@pytest.mark.parametrize("key", sorted(VARIANTS))
@SETTINGS
@given(data=st.data())
def test_analytic_jacobian_off_level_flight(key, data):
    """Every entry of A and B against central differences at random states off level flight."""
    _jacobian_case(key, data, None)


@pytest.mark.parametrize("key", [k for k in sorted(VARIANTS) if "planing" in k or k.startswith("dk2003")])
@pytest.mark.parametrize("wall", [+1, -1], ids=["lower wall", "upper wall"])
@SETTINGS
@given(data=st.data())
def test_analytic_jacobian_in_planing_contact(key, wall, data):
    """In contact on either wall, the planing partials (offset and, at dynamic speed, speed) included."""
    model, x, u, A, _ = _jacobian_case(key, data, wall)
    if model.dynamic_speed:
        # the speed column carries the speed derivative of the planing force: it must not vanish here
        iu, iq = model.state_names.index("u"), model.state_names.index("q")
        ev = model.evaluate(x, u)
        assert ev.planing.fz != 0.0 and ev.planing.dfz_dv != 0.0
        assert A[iq, iu] != 0.0


def test_speed_partials_of_the_planing_force_by_hand():
    """dF_p/dV and dF_p/dd of the module formula against differences of the force itself, on both walls."""
    R, Rc, Lt, rho, V = 0.0508, 0.0902, 1.8, 998.0, 75.0
    for d in (0.06, -0.07):
        f = planing_force(d, V, R, Rc, Lt, rho)
        assert f.contact
        h = 1e-4
        dv = (planing_force(d, V + h, R, Rc, Lt, rho).fz - planing_force(d, V - h, R, Rc, Lt, rho).fz) / (2 * h)
        dd = (planing_force(d + 1e-7, V, R, Rc, Lt, rho).fz - planing_force(d - 1e-7, V, R, Rc, Lt, rho).fz) / 2e-7
        # the force is V^2 times a function of d: dF/dV = 2 F / V exactly
        assert f.dfz_dv == pytest.approx(2.0 * f.fz / V, rel=1e-14)
        assert dv == pytest.approx(f.dfz_dv, rel=1e-8)  # central difference, truncation h^2 ~ 1e-8
        assert dd == pytest.approx(f.dfz_dd, rel=1e-6)  # central difference of a smooth force, rounding 1e-9


@SETTINGS
@given(data=st.data())
def test_delayed_cavity_partials(data):
    """With cavity memory the linearization is a delay system: out of contact the right-hand side does not
    depend on the delayed state and its state partials are the memoryless model's; in contact the delayed
    state acts only through the planing force at the transom, ``d = z_t(now) - z_c(then)``."""
    base = _model("dk2003 dynamic speed, exact").with_thrust(150.0)
    mem = PitchModel(dataclasses.replace(base.vehicle, components=dataclasses.replace(
        base.vehicle.components, cavity_memory=True)), base.op, thrust=150.0)
    x, u = _draw_state(base, data, None)
    names = mem.state_names
    ith, iz = names.index("theta"), names.index("z")
    scales = _scales(mem)
    # a delayed state whose cavity section clears the transom: the same state
    sw = float(mem.switching_delayed(x, x))
    if sw < -1e-3:
        A, _ = base.jacobian(x, u)
        _check_derivative(lambda xx: mem.rhs_delayed(0.0, xx, u, x), x, scales, A, "memory, no contact, d/dx")
        Ad = _central(lambda xd: mem.rhs_delayed(0.0, x, u, xd), x, scales, EPS ** (1 / 3))
        assert np.all(Ad == 0.0)
    # now a delayed state whose cavitator was lower: the transom planes on the upper wall of that section
    wall = data.draw(st.sampled_from([+1.0, -1.0]))
    xd = x.copy()
    v = mem.vehicle
    depth_t = x[iz] - (float(mem.x_t) - float(mem.x_ref)) * np.sin(x[ith])
    clear = float(mem.cavity_radius_transom) - float(v.body.radius)
    target_d = wall * (clear + data.draw(st.floats(0.1, 0.8)) * float(v.body.radius))
    # z_c(then) = z_d - (x_c - x_ref) sin(theta_d), theta_d = theta
    xd[iz] = depth_t - target_d + (float(mem.x_c) - float(mem.x_ref)) * np.sin(x[ith])
    assert float(mem.switching_delayed(x, xd)) > 1e-3
    pf = planing_force(target_d, x[names.index("u")], v.body.radius, mem.cavity_radius_transom, v.transom_distance,
                       v.water.density)
    assert pf.contact
    Ad = _central(lambda xx: mem.rhs_delayed(0.0, x, u, xx), xd, scales, EPS ** (1 / 3))
    # dF_p/dz_d = -dF_p/dd; dF_p/dtheta_d = dF_p/dd (x_c - x_ref) cos(theta_d)
    m, iy, xref, xt = float(v.mass.mass), float(v.mass.pitch_inertia), float(mem.x_ref), float(mem.x_t)
    dqdot_dF = -xt / iy                      # eq. (10)-(11): moment -x_t F_p about the CG
    dwdot_dF = 1.0 / m - xref * dqdot_dF     # w of the reference point: w_cg - x_ref q
    dF = {"z": -pf.dfz_dd, "theta": pf.dfz_dd * (float(mem.x_c) - xref) * np.cos(xd[ith])}
    expected = np.zeros_like(Ad)
    for s, val in dF.items():
        expected[names.index("w"), names.index(s)] = dwdot_dF * val
        expected[names.index("q"), names.index(s)] = dqdot_dF * val
    # central difference of a smooth force at h = eps^(1/3) scale: truncation ~1e-10 relative, 1e-6 ample
    assert np.allclose(Ad, expected, rtol=1e-6, atol=1e-9 * np.max(np.abs(expected)))


TRIM_CASES = {
    "paper": ("paper", {}),
    "paper small-angle": ("paper", {"kinematics": "small-angle"}),
    "paper constant speed": ("paper", {"speed": "constant"}),
    "dk2003": ("dk2003", {}),
    "dk2003 dynamic speed, exact": ("dk2003", {"speed": "dynamic", "kinematics": "exact"}),
}


@pytest.mark.parametrize("key", sorted(TRIM_CASES))
@pytest.mark.parametrize("w", [1.2, -1.5, 0.7])
def test_trim_off_level_is_an_equilibrium_of_the_right_hand_side(key, w):
    """A trim at w != 0 (so theta = atan(w/u0) != 0): the model's own right-hand side vanishes there."""
    name, comp = TRIM_CASES[key]
    model = _variant(name, **comp)
    if model.planing and abs(w) >= _clearance_wc(model):
        pytest.skip("in contact: covered by the planing trim below")
    tp = trim(model, w=w)
    ith = model.state_names.index("theta")
    expect_theta = w / model.op.speed if model.small_angle else np.arctan2(w, model.op.speed)
    assert tp.x[ith] == pytest.approx(expect_theta, rel=1e-14)
    assert abs(tp.x[ith]) > 1e-3  # the gravity split cos/sin(theta) is exercised
    xdot = tp.model.rhs(0.0, tp.x, tp.u)
    g = float(model.vehicle.water.gravity)
    L = float(model.vehicle.body.length)
    # the trim's tolerance is 1e-10 of the weight (force) and of weight x length (moment): per unit mass
    # 1e-10 g on the heave rate and 1e-10 g L / (I_y/m) on the pitch rate; 1e-8 leaves room for rounding
    iw, iq = model.state_names.index("w"), model.state_names.index("q")
    assert abs(xdot[iw]) < 1e-8 * g
    assert abs(xdot[iq]) < 1e-8 * g * L * float(model.vehicle.mass.mass) / float(model.vehicle.mass.pitch_inertia)
    if model.dynamic_speed:
        assert abs(xdot[model.state_names.index("u")]) < 1e-8 * g
    # level flight: the depth rate vanishes with theta = atan(w/u0)
    assert abs(xdot[model.state_names.index("z")]) < 1e-12 * model.op.speed
    # and the trim differs from level-flight-at-zero: the weight's split depends on theta
    tp0 = trim(model)
    assert not np.allclose(tp.u, tp0.u, rtol=1e-6, atol=0)


@pytest.mark.parametrize("comp", [{}, {"speed": "dynamic", "kinematics": "exact"}], ids=["benchmark", "dynamic"])
def test_planing_trim_is_an_equilibrium_in_contact(comp):
    """The planing equilibrium of the benchmark (the tail resting on the wall): rhs zero, contact."""
    model = _variant("dk2003", **comp)
    cl = _clearance_wc(model)
    tp = trim(model, free=("delta_c", "w"), inputs=(None, 0.0), w_guess=1.2 * cl)
    assert tp.contact and abs(tp.x[model.state_names.index("w")]) > cl
    xdot = tp.model.rhs(0.0, tp.x, tp.u)
    g = float(model.vehicle.water.gravity)
    for s in ("w", "q", "u"):
        if s in model.state_names:
            assert abs(xdot[model.state_names.index(s)]) < 1e-7 * g, s  # the trim's 1e-10 relative, rounding


def test_without_planing_the_delayed_switching_is_the_documented_constant():
    # PitchModel.switching: "Without a planing model there is no boundary: a constant -1"; the delayed entry point
    # says the same, for one state and for a batch (a different constant would move no event but is another value)
    m = PitchModel(*preset("paper"))
    assert not m.planing
    x = np.zeros(len(m.state_names))
    assert m.switching(x) == -1.0 and m.switching_delayed(x, x) == -1.0
    assert np.array_equal(m.switching_delayed(np.zeros((3, len(x))), np.zeros((3, len(x)))), -np.ones(3))
