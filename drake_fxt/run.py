"""Run the closed loop with Drake's Simulator: ``simulate(config) -> RunResult``.

A monitor stops the run cleanly, with status ``incomplete``, as soon as the
tracking error leaves the prescribed envelope (16) or the state stops being
finite.  An exception from the integrator ends it as ``failed``.  Either way
the samples logged so far are kept.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, EventStatus

from .closed_loop import ClosedLoop, make_closed_loop
from .config import Config
from .math.envelope import inside_envelope, performance_function
from .math.trajectory import sinusoidal_reference
from .systems.paper_systems import EnvelopeViolationError

#: Keys of ``RunResult.signals`` with one column per joint.
PER_JOINT = ("q", "qdot", "q_des", "qdot_des", "qddot_des", "z1", "S1", "s", "v", "u", "hbar",
             "sigma_joints")
#: Keys of ``RunResult.signals`` with one value per sample.
SCALAR = ("sigma", "theta_hat", "tau_hat")


@dataclass
class RunResult:
    """What one simulation produced; writers and verifiers read only this.

    ``signals`` maps each name of :data:`PER_JOINT` to an (N, n) array and
    each of :data:`SCALAR` to an (N,) array, sampled at ``t``.  ``sigma`` is
    joint 0's performance function; ``sigma_joints`` holds every joint's.
    """

    config: Config
    t: np.ndarray
    signals: dict[str, np.ndarray]
    status: str
    reason: str | None
    t_end: float
    wall_time: float
    stats: dict[str, Any] = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        """``t`` and every signal, as written to ``trajectory.npz``."""
        return {"t": self.t, **self.signals}


def envelope_monitor(loop: ClosedLoop):
    """A Simulator monitor that terminates on leaving (16) or on non-finite state.

    Uses the same math functions as the controller: (17) and (16).
    """
    P = loop.config.controller.params()
    qd_cfg = loop.config.scenario.q_desired
    n = P.n
    plant = loop.plant
    reason: dict[str, Any] = {}

    def monitor(root_context: Context) -> EventStatus:
        t = root_context.get_time()
        x = root_context.get_continuous_state_vector().CopyToVector()
        if not np.all(np.isfinite(x)):
            reason.update(reason="state became non-finite", time=t)
            return EventStatus.ReachedTermination(loop.diagram, reason["reason"])
        q = plant.GetPositions(plant.GetMyContextFromRoot(root_context))[:n]
        qd = sinusoidal_reference(t, qd_cfg.offset, qd_cfg.cos_amplitude, qd_cfg.sin_amplitude,
                                  qd_cfg.frequency)[0]
        sigma = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)[0]
        inside = inside_envelope(q - qd, sigma, P.k1, P.k2)
        if not np.all(inside):
            i = int(np.argmin(inside))
            reason.update(reason=f"tracking error of joint {i} left the prescribed envelope (16)"
                          f" at t = {t:.6g} s (z1 = {q[i] - qd[i]:.4g}, bounds "
                          f"{-P.k1[i] * sigma[i]:.4g} .. {P.k2[i] * sigma[i]:.4g})", time=t)
            return EventStatus.ReachedTermination(loop.diagram, reason["reason"])
        return EventStatus.Succeeded()

    monitor.reason = reason  # type: ignore[attr-defined]
    return monitor


def _collect(loop: ClosedLoop, context: Context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    n = loop.config.n
    logs = {k: s.FindLog(context) for k, s in loop.loggers.items()}
    t = logs["plant_state"].sample_times().copy()
    m = len(t)

    def data(key: str) -> np.ndarray:
        d = logs[key].data().T
        return d[:m].copy()  # every logger shares the sample times

    x, d, sig = data("plant_state"), data("desired_state"), data("performance_bound")
    signals = {
        "q": x[:, :n], "qdot": x[:, n:2 * n],
        "q_des": d[:, :n], "qdot_des": d[:, n:2 * n], "qddot_des": d[:, 2 * n:],
        "z1": data("tracking_error"), "S1": data("transformed_error"),
        "s": data("sliding_surface"), "v": data("commanded_torque"),
        "u": data("applied_torque"), "hbar": data("hbar"),
        "sigma_joints": sig, "sigma": sig[:, 0].copy(),
        "theta_hat": data("theta_hat")[:, 0], "tau_hat": data("tau_hat")[:, 0],
    }
    return t, signals


def _integrator_stats(sim: Simulator) -> dict[str, Any]:
    integ = sim.get_integrator()
    stats: dict[str, Any] = {"scheme": type(integ).__name__}
    for name in ("num_steps_taken", "num_derivative_evaluations",
                 "num_step_shrinkages_from_error_control",
                 "num_step_shrinkages_from_substep_failures",
                 "smallest_adapted_step_size_taken", "largest_step_size_taken",
                 "actual_initial_step_size_taken"):
        getter = getattr(integ, f"get_{name}", None)
        if getter is not None:
            try:
                val = getter()
            except RuntimeError:
                continue
            stats[name] = float(val) if isinstance(val, float) else val
    return stats


def simulate(config: Config, *, progress: bool = False, chunks: int = 200,
             loop: ClosedLoop | None = None) -> RunResult:
    """Simulate ``config`` for ``scenario.t_final`` seconds.

    Parameters
    ----------
    config : Config
        A validated configuration.
    progress : bool
        Show a tqdm progress bar over simulated time.
    chunks : int
        The run advances in this many equal pieces (progress granularity).
    loop : ClosedLoop, optional
        A prebuilt closed loop for ``config`` (default: built here).

    Returns
    -------
    RunResult
        Status ``complete``, ``incomplete`` (monitor stop or interrupt) or
        ``failed`` (integrator exception), with everything logged until then.
    """
    loop = make_closed_loop(config) if loop is None else loop
    sim = Simulator(loop.diagram)
    ApplySimulatorConfig(config.simulator, sim)
    ctx = sim.get_mutable_context()
    loop.set_initial_conditions(ctx)
    monitor = envelope_monitor(loop)
    sim.set_monitor(monitor)
    t_final = float(config.scenario.t_final)
    status, reason = "complete", None
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=t_final, unit="sim-s", bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f}"
                   " sim-s [{elapsed}<{remaining}]")
    start = time.perf_counter()
    try:
        sim.Initialize()
        for k in range(1, chunks + 1):
            t_next = t_final * k / chunks
            st = sim.AdvanceTo(t_next)
            if bar is not None:
                bar.update(ctx.get_time() - bar.n)
            if st.reason() == st.ReturnReason.kReachedTerminationCondition:
                status = "incomplete"
                reason = monitor.reason.get("reason", st.message())
                break
    except EnvelopeViolationError as e:
        status, reason = "incomplete", f"{e} during an integration step"
    except KeyboardInterrupt:
        status, reason = "incomplete", f"interrupted by the user at t = {ctx.get_time():.6g} s"
    except RuntimeError as e:
        status, reason = "failed", f"integration failed at t = {ctx.get_time():.6g} s: {e}"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    t, signals = _collect(loop, ctx)
    stats = _integrator_stats(sim)
    stats["simulator_config"] = {f.name: getattr(config.simulator, f.name)
                                 for f in type(config.simulator).__fields__}
    return RunResult(config=config, t=t, signals=signals, status=status, reason=reason,
                     t_end=float(ctx.get_time()), wall_time=wall, stats=stats)
