"""Run the closed loop with Drake's Simulator: ``simulate(config) -> RunResult``.

A run ends with status ``incomplete`` as soon as the tracking error leaves the
prescribed envelope (16) or the state stops being finite or diverges: for the
reference implementation and the baselines a per-step monitor stops it cleanly;
the compiled paths (``fused``, ``compiled``) raise from inside the evaluation
(the envelope at any evaluation, a bad state at the next logged sample) and
:func:`simulate` catches it.  Another exception from the integrator ends it as
``failed``.  Either way the samples logged so far are kept.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, EventStatus

from .closed_loop import ClosedLoop, make_closed_loop
from .compiled import DIVERGED
from .config import Config
from .math.baselines import error_surface
from .math.envelope import (
    envelope_bounds,
    inside_envelope,
    performance_function,
    transformed_error,
)
from .math.trajectory import sinusoidal_reference
from .systems.compiled import StateDivergedError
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


#: Relative distance to an envelope bound (of the envelope's width) below which
#: an integrator failure is attributed to the envelope: there (20) is singular.
BOUNDARY_FRACTION = 1e-3


def envelope_margin(loop: ClosedLoop, root_context: Context
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(margin, z1, lower, upper)`` of (16) at the context's time and plant state.

    ``margin_i`` is the distance of z1_i to the nearer bound divided by the
    envelope's width; it is negative outside.  Uses (17) and (16), the same
    functions as the controller.
    """
    P = loop.params
    qd_cfg = loop.config.scenario.q_desired
    t = root_context.get_time()
    q = loop.positions(root_context)[:P.n]
    qd = sinusoidal_reference(t, qd_cfg.offset, qd_cfg.cos_amplitude, qd_cfg.sin_amplitude,
                              qd_cfg.frequency)[0]
    sigma = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)[0]
    lo, hi = envelope_bounds(sigma, P.k1, P.k2)
    z1 = q - qd
    inside = inside_envelope(z1, sigma, P.k1, P.k2)
    margin = np.where(inside, np.minimum(z1 - lo, hi - z1) / (hi - lo), -1.0)
    return margin, z1, lo, hi


def _envelope_text(i: int, t: float, z1: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> str:
    return (f"at t = {t:.6g} s (z1 = {z1[i]:.4g}, bounds {lo[i]:.4g} .. {hi[i]:.4g})")


def envelope_monitor(loop: ClosedLoop):
    """A Simulator monitor that stops on non-finite or diverging state, and on leaving (16).

    The envelope (16) is a hard limit only for the paper controller with its
    transform (20); other controllers are judged on it by the metrics.
    """
    reason: dict[str, Any] = {}

    def monitor(root_context: Context) -> EventStatus:
        t = root_context.get_time()
        x = root_context.get_continuous_state_vector().CopyToVector()
        if not np.all(np.isfinite(x)):
            reason.update(reason=f"state became non-finite at t = {t:.6g} s", time=t)
            return EventStatus.ReachedTermination(loop.diagram, reason["reason"])
        if np.max(np.abs(x)) > DIVERGED:
            reason.update(reason=f"state diverged (|x| > {DIVERGED:g}) at t = {t:.6g} s", time=t)
            return EventStatus.ReachedTermination(loop.diagram, reason["reason"])
        if not loop.uses_envelope:
            return EventStatus.Succeeded()
        margin, z1, lo, hi = envelope_margin(loop, root_context)
        if np.any(margin < 0):
            i = int(np.argmin(margin))
            reason.update(reason=f"tracking error of joint {i + 1} left the prescribed envelope "
                          f"(16) {_envelope_text(i, t, z1, lo, hi)}", time=t)
            return EventStatus.ReachedTermination(loop.diagram, reason["reason"])
        return EventStatus.Succeeded()

    monitor.reason = reason  # type: ignore[attr-defined]
    return monitor


def _diagnose_failure(loop: ClosedLoop, root_context: Context, err: Exception
                      ) -> tuple[str, str]:
    """Status and reason for an integrator exception at the last accepted state."""
    t = root_context.get_time()
    margin, z1, lo, hi = envelope_margin(loop, root_context)
    i = int(np.argmin(margin))
    if loop.uses_envelope and margin[i] < BOUNDARY_FRACTION:
        return "incomplete", (
            f"tracking error of joint {i + 1} reached the boundary of the prescribed envelope (16) "
            f"{_envelope_text(i, t, z1, lo, hi)}, where the transform (20) is singular; "
            f"the integrator stopped: {err}")
    return "failed", f"integration failed at t = {t:.6g} s: {err}"


#: The classical sliding variable s = e_dot + Lambda e is logged as ``s`` for the
#: controllers that have no surface of their own, with this Lambda.
S_EQUIVALENT_LAMBDA = 5.0


def _collect(loop: ClosedLoop, context: Context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Signals of the run folder from the loggers; z1, S1 and sigma from (16)-(20).

    For controllers without them, ``hbar``, ``theta_hat`` and ``tau_hat`` are
    zero, ``s`` is ``e_dot + 5 e`` and ``theta_hat`` of the full-weight RBF
    baseline is ``||W||_F^2 / kN``, the paper's theta read off its weights.
    """
    cfg = loop.config
    n = cfg.n
    P = cfg.controller.params()
    logs = {k: s.FindLog(context) for k, s in loop.loggers.items()}
    # Every logger samples at the same times; a run interrupted during a publish
    # event can leave the last sample in some loggers only: keep the common ones.
    m = min(len(log.sample_times()) for log in logs.values())
    t = logs["plant_state"].sample_times()[:m].copy()

    def data(key: str) -> np.ndarray:
        d = logs[key].data().T
        return d[:m].copy()

    x, d = data("plant_state"), data("desired_state")
    q, qdot, q_des, qdot_des = x[:, :n], x[:, n:2 * n], d[:, :n], d[:, n:2 * n]
    z1 = q - q_des
    sigma = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)[0].reshape(m, n)
    zeros = np.zeros((m, n))
    if "sliding_surface" in logs:
        s = data("sliding_surface")
    else:
        s = error_surface(q, qdot, q_des, qdot_des, S_EQUIVALENT_LAMBDA)
    if "theta_hat" in logs:
        theta = data("theta_hat")[:, 0]
    elif "weight_norm" in logs:
        theta = data("weight_norm")[:, 0] / P.kN
    else:
        theta = np.zeros(m)
    signals = {
        "q": q, "qdot": qdot, "q_des": q_des, "qdot_des": qdot_des, "qddot_des": d[:, 2 * n:],
        "z1": z1, "S1": transformed_error(z1, sigma, P.k1, P.k2), "s": s,
        "v": data("commanded_torque"), "u": data("applied_torque"),
        "hbar": data("hbar") if "hbar" in logs else zeros,
        "sigma_joints": sigma, "sigma": sigma[:, 0].copy(), "theta_hat": theta,
        "tau_hat": data("tau_hat")[:, 0] if "tau_hat" in logs else np.zeros(m),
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


def _advance(sim: Simulator, monitor: Any, t_final: float, chunks: int, bar: Any
             ) -> tuple[str, str | None]:
    """Advance to ``t_final`` in ``chunks`` pieces; stop early on the monitor's word."""
    ctx = sim.get_context()
    sim.Initialize()
    for k in range(1, chunks + 1):
        st = sim.AdvanceTo(t_final * k / chunks)
        if bar is not None:
            bar.update(ctx.get_time() - bar.n)
        if st.reason() == st.ReturnReason.kReachedTerminationCondition:
            return "incomplete", monitor.reason.get("reason", st.message())
    return "complete", None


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
        Status ``complete``, ``incomplete`` (monitor stop, an envelope or
        divergence error of a compiled path, or interrupt) or ``failed``
        (another integrator exception), with everything logged until then.
    """
    loop = make_closed_loop(config) if loop is None else loop
    sim = Simulator(loop.diagram)
    ApplySimulatorConfig(config.simulator, sim)
    ctx = sim.get_mutable_context()
    loop.set_initial_conditions(ctx)
    monitor = envelope_monitor(loop)
    if not loop.checks_in_evaluation:
        sim.set_monitor(monitor)
    t_final = float(config.scenario.t_final)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=t_final, unit="sim-s", bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f}"
                   " sim-s [{elapsed}<{remaining}]")
    start = time.perf_counter()
    gc_was_enabled = gc.isenabled()
    try:
        # The loop allocates only short-lived arrays; collecting cycles during the
        # run costs time and frees nothing (docs/performance.md).
        gc.disable()
        # Non-finite values are detected and reported below, not warned about.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            status, reason = _advance(sim, monitor, t_final, chunks, bar)
    except (EnvelopeViolationError, StateDivergedError) as e:
        status, reason = "incomplete", f"{e} during an integration step"
    except KeyboardInterrupt:
        status, reason = "incomplete", f"interrupted by the user at t = {ctx.get_time():.6g} s"
    except RuntimeError as e:
        status, reason = _diagnose_failure(loop, ctx, e)
    finally:
        if gc_was_enabled:
            gc.enable()
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    t, signals = _collect(loop, ctx)
    stats = _integrator_stats(sim)
    stats["simulator_config"] = {f.name: getattr(config.simulator, f.name)
                                 for f in type(config.simulator).__fields__}
    return RunResult(config=config, t=t, signals=signals, status=status, reason=reason,
                     t_end=float(ctx.get_time()), wall_time=wall, stats=stats)
