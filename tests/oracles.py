"""Independent references for the tests and the benchmarks (not part of the library).

:func:`solve_ivp_sample` runs one Monte Carlo sample's closed loop with
:func:`scipy.integrate.solve_ivp` on the scalar :meth:`supercav.eom.PitchModel.rhs`: an
integrator that shares no code with :func:`supercav.simulate.closedloop.simulate_closed_loop`.
Imported by the tests (``tests/`` is on the path) and by ``benchmarks/montecarlo_bench.py`` (by
file path).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from supercav.eom import PitchModel
from supercav.uncertainty import apply_actuators, apply_values
from supercav.trimming import trim

__all__ = ["solve_ivp_sample"]


def solve_ivp_sample(problem, values: dict, *, method: str = "DOP853", rtol: float = 1e-10,
                     atol: float = 1e-12) -> dict | None:
    """Reference run of one sample with :func:`scipy.integrate.solve_ivp`.

    The same closed loop, disturbance, position limits and first-order lags (with their rate
    limits) as :func:`supercav.montecarlo.nonlinear.run_batch`, the sample's own ``actuators.*``
    values applied, the scalar :meth:`supercav.eom.PitchModel.rhs` (a lagged deflection is a state
    of the same ODE: ``d' = sat_r((sat(c) - d) / tau_a)``); no divergence stop, no event location.
    A rate limit without a lag (a ramp defined step by step) is refused.  Returns
    ``{"nl_final_dev_w", "nl_final_dev_q", "nl_max_dev_w", "nl_max_dev_q" (on the nodes of
    run_batch), "nfev", "success"}`` or None for an invalid sample.
    """
    spec = problem.nonlinear
    try:
        v, op = apply_values(problem.vehicle, problem.op, values)
        acts = apply_actuators(spec.nominal_actuators(), values)
        spec.check_actuator_values(values)
        tp = trim(PitchModel(v, op))
    except (ValueError, TypeError):
        return None
    ramp = [j for j, a in enumerate(acts) if a.rate_limit is not None and a.time_constant == 0.0]
    if ramp:
        raise ValueError("solve_ivp_sample models position limits and lags (with their rate limits); a rate limit "
                         "without a lag is a ramp defined step by step")
    model = tp.model
    K = np.asarray(problem.controller.K, dtype=float)
    names = model.state_names
    n = len(names)
    x0 = tp.x.copy()
    for name, val in spec.disturbance:
        x0[names.index(name)] += val
    lo = np.array([-a.deflection_limit if a.deflection_limit is not None else -np.inf for a in acts])
    lag = np.array([j for j, a in enumerate(acts) if a.time_constant > 0], dtype=int)
    tau = np.array([acts[j].time_constant for j in lag])
    rate = np.array([np.inf if acts[j].rate_limit is None else acts[j].rate_limit for j in lag])

    def rhs(t, y):
        x = y[:n]
        u = np.clip(tp.u - K @ (x - tp.x), lo, -lo)
        if not lag.size:
            return model.rhs(t, x, u)
        dd = np.clip((u[lag] - y[n:]) / tau, -rate, rate)
        u[lag] = y[n:]
        return np.concatenate([model.rhs(t, x, u), dd])

    y0 = np.concatenate([x0, tp.u[lag]]) if lag.size else x0
    grid = spec.nodes  # the nodes of run_batch
    sol = solve_ivp(rhs, (0.0, spec.t_end), y0, method=method, rtol=rtol, atol=atol, t_eval=grid)
    xf = sol.y[:n, -1]
    iw, iq = names.index("w"), names.index("q")
    return {"nl_final_dev_w": float(xf[iw] - tp.x[iw]), "nl_final_dev_q": float(xf[iq] - tp.x[iq]),
            "nl_max_dev_w": float(np.max(np.abs(sol.y[iw] - tp.x[iw]))),
            "nl_max_dev_q": float(np.max(np.abs(sol.y[iq] - tp.x[iq]))),
            "nfev": int(sol.nfev), "success": bool(sol.success)}
