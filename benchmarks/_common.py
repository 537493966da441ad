"""Shared helpers of the benchmark scripts (not part of the package)."""

from __future__ import annotations

import dataclasses
import json
import statistics
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from drake_fxt.config import Config, load_config
from drake_fxt.math.trajectory import sinusoidal_reference
from drake_fxt.metrics import compute_metrics
from drake_fxt.plant.dynamics import ArmDynamics, model_plant
from drake_fxt.run import simulate
from drake_fxt.trajectories import desired_state_at, waypoint_trajectory


def scheme_config(base: Config, scheme: str, step: float, error_control: bool,
                  accuracy: float, t_final: float) -> Config:
    cfg = dataclasses.replace(base)
    cfg.simulator = SimulatorConfig(integration_scheme=scheme, max_step_size=step,
                                    accuracy=accuracy, use_error_control=error_control)
    cfg.scenario = dataclasses.replace(base.scenario, t_final=t_final)
    return cfg


def run_once(cfg: Config) -> dict:
    start = time.perf_counter()
    res = simulate(cfg)
    wall = time.perf_counter() - start
    m = compute_metrics(res)
    return {"status": res.status, "wall": wall, "t_end": res.t_end, "_z1": res.signals["z1"],
            "evals": m["integrator"].get("num_derivative_evaluations"),
            "steps": m["integrator"].get("num_steps_taken"),
            "max_abs_z1": m["max_abs_z1_window"], "settle_002": m["settling_time"]["0.02"],
            "settle_005": m["settling_time"]["0.05"]}


def median_runs(cfg: Config, repeats: int) -> dict:
    runs = [run_once(cfg) for _ in range(repeats)]
    walls = [r["wall"] for r in runs]
    out = dict(runs[0])
    out.update(wall_min=min(walls), wall_median=statistics.median(walls), wall_max=max(walls))
    return out


def rel_change(a, b) -> float | None:
    if a is None or b is None:
        return None
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.abs(b)))


def write_rows(path: str, rows: list[dict]) -> None:
    """Write ``rows`` as JSON, without the private ``_`` keys (arrays)."""
    clean = [{k: v for k, v in row.items() if not k.startswith("_")} for row in rows]
    with open(path, "w") as f:
        json.dump(clean, f, indent=2)


def paper() -> Config:
    return load_config()


def run_scipy(cfg: Config, t_final: float, rtol: float) -> dict:
    """SciPy's RK45 on the NumPy closed loop, logged on the same grid as Drake's runs."""
    from scipy.integrate import solve_ivp

    from drake_fxt.math.trajectory import sinusoidal_reference
    from drake_fxt.metrics import T_STEADY, settling_time
    from drake_fxt.reference import closed_loop_rhs, initial_state

    f = closed_loop_rhs(cfg)
    calls = [0]

    def rhs(t, x):
        calls[0] += 1
        return f(t, x)

    t_eval = np.arange(0.0, t_final + 1e-12, cfg.output.log_period)
    start = time.perf_counter()
    with np.errstate(all="ignore"):
        sol = solve_ivp(rhs, (0.0, t_final), initial_state(cfg), method="RK45", rtol=rtol,
                        atol=rtol * 1e-3, t_eval=t_eval)
    wall = time.perf_counter() - start
    n = cfg.n
    qd = cfg.scenario.q_desired
    q_des = np.array([sinusoidal_reference(t, qd.offset, qd.cos_amplitude, qd.sin_amplitude,
                                           qd.frequency)[0] for t in sol.t])
    z1 = sol.y[:n].T - q_des
    win = sol.t >= T_STEADY
    return {"status": "complete" if sol.status == 0 else "failed", "wall": wall,
            "t_end": float(sol.t[-1]), "_z1": z1, "evals": calls[0], "steps": int(sol.t.size),
            "max_abs_z1": np.abs(z1[win]).max(axis=0).tolist() if win.any() else None,
            "settle_002": [settling_time(sol.t, z1[:, i], 0.02) for i in range(n)],
            "settle_005": [settling_time(sol.t, z1[:, i], 0.05) for i in range(n)]}


def median_scipy(cfg: Config, t_final: float, repeats: int, rtol: float) -> dict:
    runs = [run_scipy(cfg, t_final, rtol) for _ in range(repeats)]
    walls = [r["wall"] for r in runs]
    out = dict(runs[0])
    out.update(wall_min=min(walls), wall_median=statistics.median(walls), wall_max=max(walls))
    return out


def desired_path(cfg: Config, t_end: float, dt: float = 1e-3) -> dict[str, np.ndarray]:
    """The configured q_d on a grid of [0, t_end] and the torques it needs on the model.

    Rows per sample: ``q`` (q_d), ``abs_qdot`` |q_d'|, ``abs_gravity`` |G(q_d)| and
    ``abs_torque`` |M q_d'' + C q_d' + G|, for the sinusoid or the waypoints.
    """
    dyn = ArmDynamics(*model_plant(cfg))
    qd = cfg.scenario.q_desired
    wp = qd.waypoints
    traj = waypoint_trajectory(wp.times, wp.positions, cfg.n) if qd.uses_waypoints else None
    rows = []
    for t in np.arange(0.0, t_end + dt / 2, dt):
        q, v, a = (desired_state_at(traj, t) if traj is not None else
                   sinusoidal_reference(t, qd.offset, qd.cos_amplitude, qd.sin_amplitude,
                                        qd.frequency))
        M, Cv, G = dyn(q, v, v)
        rows.append((q, np.abs(v), np.abs(G), np.abs(M @ a + Cv + G)))
    q, v, g, tau = (np.array(x) for x in zip(*rows, strict=True))
    return {"q": q, "abs_qdot": v, "abs_gravity": g, "abs_torque": tau}
