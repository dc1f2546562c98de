"""Analytic partial derivatives of the pitch-plane model, [Cao2011, eqs. 18-32].

The force partials come from :mod:`supercav.hydro` (the chain rule of eqs. 21, 28-31) and the kinematics
``w_l = w_cg - q x_i`` of eq. (27); the state Jacobian then maps ``(u_b, w_cg, q)`` to the states through
the reference point, ``w_cg = w + q x_ref``.  Numbers or arrays over samples alike, for the model of
:class:`supercav.eom.PitchModel` (passed in: this module does not import it).
"""

from __future__ import annotations

import numpy as np

from supercav.rigidbody import gravity_partials

__all__ = ["force_partials", "jacobian"]



def force_partials(model, x, u):
    """Body-z force, pitching moment and body-x force with their partials over
    ``(u_b, w_cg, q, delta_c, delta_f)`` [Cao2011, eqs. 18-31].

    Returns
    -------
    ev : Evaluation
        At ``(x, u)``.
    dFz, dM, dFx : tuple of 5
        Partials [N s/m, N s/m, N s/rad, N/rad, N/rad] (moment: times m), numbers or arrays (N,).

    Notes
    -----
    The force partials come from :mod:`supercav.hydro` (the chain rule of eqs. 21, 28-31) and the
    kinematics ``w_l = w_cg - q x_i`` of eq. (27): ``dw_l/dw_cg = 1``, ``dw_l/dq = -x_i``; the
    planing offset ``d = L_t w_c / u_b``.
    """
    ev = model.evaluate(x, u, check=False)
    ub, w, q, theta, z = model.unpack(x)
    w_cg = w + q * model.x_ref
    c, f, p = ev.cavitator, ev.fins, ev.planing
    lt = model.vehicle.transom_distance

    def surf(sf, xi, col):
        s0, s1, s2 = sf[..., 0], sf[..., 1], sf[..., 2]
        cols = [s0, s1, -xi * s1, 0.0, 0.0]
        cols[col] = s2
        return cols

    w_c = w_cg - q * model.x_c
    pd = p.dfz_dd * lt / ub
    pz = (p.dfz_dv - p.dfz_dd * lt * w_c / ub**2, pd, -model.x_c * pd, 0.0, 0.0)
    cz, fz_ = surf(c.dfz, model.x_c, 3), surf(f.dfz, model.x_f, 4)
    cx, fx_ = surf(c.dfx, model.x_c, 3), surf(f.dfx, model.x_f, 4)
    dFz = tuple(a + b + e for a, b, e in zip(cz, fz_, pz))
    dFx = tuple(a + b for a, b in zip(cx, fx_))
    dM = tuple(-model.x_c * a - model.x_f * b - model.x_t * e for a, b, e in zip(cz, fz_, pz))
    return ev, dFz, dM, dFx

def jacobian(model, x, u) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobians ``(df/dx, df/du)`` at ``(x, u)``, [Cao2011, eqs. 18-32].

    Shapes ``(n, n), (n, 2)`` for one state, ``(N, n, n), (N, n, 2)`` for N.  The force partials of
    :meth:`force_partials`, then the reference-point map ``w_cg = w + q x_ref``.  Without cavity
    memory only (a delay model has no finite-dimensional Jacobian).
    """
    v = model.vehicle
    g, m, iy = v.water.gravity, v.mass.mass, v.mass.pitch_inertia
    ev, Fz, M, Fx = force_partials(model, x, u)
    ub, w, q, theta, z = model.unpack(x)
    w_cg = w + q * model.x_ref
    lead = np.broadcast_shapes(np.shape(x)[:-1], np.shape(u)[:-1], np.shape(ub), np.shape(Fz[0]))
    dgx, dgz = gravity_partials(g, theta, model.small_angle)
    if model.small_angle:
        dz = {"u": -theta, "w": 1.0, "theta": -ub}
    else:
        st, ct = np.sin(theta), np.cos(theta)
        dz = {"u": -st, "w": ct, "theta": -ub * ct - w * st}
    # derivatives of (qdot, w_cg_dot, udot) over (u_b, w_cg, q, dc, df)
    qd = [a / iy for a in M]
    wcg_d = [a / m + b for a, b in zip(Fz, (q, 0.0, ub, 0.0, 0.0))]
    wd = [a - model.x_ref * b for a, b in zip(wcg_d, qd)]
    ud = [a / m + b for a, b in zip(Fx, (0.0, -q, -w_cg, 0.0, 0.0))]
    names = model.state_names
    idx = {s: i for i, s in enumerate(names)}
    n = len(names)
    a = [[0.0] * n for _ in range(n)]  # entries: numbers, or arrays over samples
    b = [[0.0, 0.0] for _ in range(n)]
    for sname, row, gterm in (("w", wd, dgz), ("q", qd, 0.0), ("u", ud, -dgx)):
        if sname not in idx:
            continue
        i = idx[sname]
        # map (u_b, w_cg, q) columns to state columns: d/dw = d/dw_cg, d/dq = d/dq + x_ref d/dw_cg
        cols = {"u": row[0], "w": row[1], "q": row[2] + model.x_ref * row[1]}
        for k, val in cols.items():
            if k in idx:
                a[i][idx[k]] = a[i][idx[k]] + val
        a[i][idx["theta"]] = a[i][idx["theta"]] + gterm
        b[i] = [row[3], row[4]]
    a[idx["theta"]][idx["q"]] = 1.0
    for k, val in dz.items():
        if k in idx:
            a[idx["z"]][idx[k]] = a[idx["z"]][idx[k]] + val
    if lead == ():
        return np.array(a, dtype=float), np.array(b, dtype=float)
    A = np.empty(lead + (n, n))
    B = np.empty(lead + (n, 2))
    for i in range(n):
        for j in range(n):
            A[..., i, j] = a[i][j]
        B[..., i, 0], B[..., i, 1] = b[i]
    return A, B
