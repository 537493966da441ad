"""LeafSystems over the compiled chain of :mod:`drake_fxt.compiled` (docs/performance.md).

:class:`CompiledFixedTimeController` (``controller.implementation: compiled``)
fuses the controller (29)-(41), the auxiliary system (24), the adaptive laws
(42)-(43) and the reference of Section 4 into one system, wired to the
MultibodyPlant through the ``Saturation`` block like the reference systems.
:class:`CompiledClosedLoop` (``fused``, the default) also holds the arm, in the
closed form (1) whose parameters are read off the MultibodyPlant, the
saturation (2) and the disturbance: one Python callback per derivative
evaluation.  The per-equation systems of :mod:`drake_fxt.systems.paper_systems`
are the ``reference`` implementation; tests check that all three give the
same run to within rounding.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, ContinuousStateIndex, LeafSystem

from ..compiled import (
    DIVERGED,
    NONFINITE,
    OUTPUTS,
    Trajectory,
    out_size,
    pack_params,
    require_extension,
)
from ..math.control import ControlParams
from .paper_systems import EnvelopeViolationError


class StateDivergedError(RuntimeError):
    """The closed-loop state became non-finite or exceeded :data:`DIVERGED` in magnitude."""


def _raise_for(code: int, t: float, buf: np.ndarray, P: ControlParams, *,
               accepted: bool) -> None:
    """Turn a compiled call's code into the matching exception, or let it pass.

    Leaving the envelope (16) raises at any evaluation, as in
    :class:`FixedTimeController`.  A non-finite or diverged state raises only
    for an ``accepted`` state (a logged sample): in a trial stage of an
    error-controlled step it yields non-finite or huge derivatives, the step
    is rejected and retried smaller, as for the reference systems, whose
    monitor also looks at accepted states only.
    """
    if code == NONFINITE:
        if accepted:
            raise StateDivergedError(f"state became non-finite at t = {t:.6g} s")
        return
    if code < 0:
        if accepted:
            raise StateDivergedError(f"state diverged (|x| > {DIVERGED:g}) at t = {t:.6g} s")
        return
    n = P.n
    z1 = buf[OUTPUTS.index("z1") * n + code]
    sigma = buf[OUTPUTS.index("sigma") * n + code]
    raise EnvelopeViolationError(t, code, float(z1), -P.k1[code] * sigma, P.k2[code] * sigma)


class CompiledFixedTimeController(LeafSystem):
    """Controller, auxiliary system and adaptive laws of the paper, fused and compiled.

    Continuous state ``[hbar (n); theta_hat; tau_hat]`` (24), (42), (43), zero
    by default.  Inputs: ``plant_state`` [q; qdot] (2n) and ``applied_torque``
    u = sat(v) (n), which only the derivative of hbar (24) reads.  Outputs:
    ``commanded_torque`` v (41) and ``sliding_surface`` s (29), which depend on
    time, ``plant_state`` and the state, and ``controller_state``, the state
    alone.  The reference q_d(t) is computed inside from ``trajectory``.

    ``auxiliary = False`` keeps hbar at 0 and ``adaptation = False`` keeps
    theta_hat and tau_hat at 0 (the ablations of ``controller.ablation``).
    Evaluating at a state outside the envelope (16) raises
    :class:`EnvelopeViolationError`, as :class:`FixedTimeController` does; a
    non-finite or diverged state raises :class:`StateDivergedError` when
    ``sliding_surface`` is evaluated there (every logged sample).  One buffer is
    shared by all contexts: safe as long as a system is not simulated from two
    threads at once.
    """

    def __init__(self, P: ControlParams, trajectory: Trajectory, *, auxiliary: bool = True,
                 adaptation: bool = True) -> None:
        super().__init__()
        self._ext = require_extension()
        self.P = P
        self.n = n = P.n
        self.params = pack_params(P, trajectory, auxiliary=auxiliary, adaptation=adaptation)
        self._buf = np.zeros(out_size(n))
        self._kernel = self._ext.Kernel(self.params, None, self._buf, None)
        self._v = slice(0, n)
        self._s = slice(OUTPUTS.index("s") * n, (OUTPUTS.index("s") + 1) * n)
        self._xdot = slice(OUTPUTS.index("hbar_dot") * n, out_size(n))
        self.state_port = self.DeclareVectorInputPort("plant_state", 2 * n)
        self.u_port = self.DeclareVectorInputPort("applied_torque", n)
        self.DeclareContinuousState(n + 2)
        deps = {self.time_ticket(), self.xc_ticket(), self.state_port.ticket()}
        self.DeclareVectorOutputPort("commanded_torque", n, self._calc_v,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("sliding_surface", n, self._calc_s,
                                     prerequisites_of_calc=deps)
        self.DeclareStateOutputPort("controller_state", ContinuousStateIndex(0))

    def _evaluate(self, context: Context, u: np.ndarray | None, accepted: bool = False
                  ) -> np.ndarray:
        """One compiled call into the shared buffer; raises on a bad state (_raise_for)."""
        t = context.get_time()
        buf = self._buf
        code = self._kernel.evaluate(t, self.state_port.Eval(context),
                                     context.get_continuous_state_vector().CopyToVector(), u)
        if code != -1:
            _raise_for(code, t, buf, self.P, accepted=accepted)
        return buf

    def _calc_v(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._evaluate(context, None)[self._v])

    def _calc_s(self, context: Context, output: BasicVector) -> None:
        # Logged at every sample, so this is where an accepted bad state stops the run.
        output.SetFromVector(self._evaluate(context, None, accepted=True)[self._s])

    def DoCalcTimeDerivatives(self, context: Context, derivatives) -> None:  # noqa: N802
        """hbar_dot (24), theta_hat_dot (42), tau_hat_dot (43) in one compiled call."""
        buf = self._evaluate(context, self.u_port.Eval(context))
        derivatives.SetFromVector(buf[self._xdot])


#: The fused loop's ``signals`` output: these blocks of n values, in this order.
FUSED_SIGNALS = ("v", "u", "s", "q_d", "q_d_dot", "q_d_ddot")


class CompiledClosedLoop(LeafSystem):
    """The paper's whole closed loop, arm included, as one compiled vector field.

    Continuous state ``[q; qdot; hbar; theta_hat; tau_hat]`` (3n + 2, n = 2).
    The arm is eq. (1) with the closed-form M, C, G of Section 4, whose
    parameters ``plant`` (:func:`drake_fxt.compiled.pack_plant`) come from the
    MultibodyPlant (:func:`drake_fxt.plant.arm.lumped_parameters`); the applied
    torque is ``sat(v) + a sin(t)`` as in the diagram of the other
    implementations.  Outputs: ``closed_loop_state`` (the state) and
    ``signals`` = [v; u; s; q_d; q_d_dot; q_d_ddot] (6n), for logging.
    Errors as :class:`CompiledFixedTimeController`, the accepted-state check
    being in ``signals``; the same note on threads applies.
    """

    def __init__(self, P: ControlParams, trajectory: Trajectory, plant: np.ndarray, *,
                 auxiliary: bool = True, adaptation: bool = True) -> None:
        super().__init__()
        self._ext = require_extension()
        if P.n != 2:
            raise ValueError(f"controller.M0: the fused loop's arm has 2 joints, got {P.n}")
        self.P = P
        self.n = n = P.n
        self.params = pack_params(P, trajectory, auxiliary=auxiliary, adaptation=adaptation)
        self.plant = np.asarray(plant, float).copy()
        self._buf = np.zeros(out_size(n))
        self._xdot = np.zeros(3 * n + 2)
        self._kernel = self._ext.Kernel(self.params, self.plant, self._buf, self._xdot)
        self._closed_loop = self._kernel.closed_loop
        self._pick = np.concatenate([np.arange(OUTPUTS.index(k) * n, (OUTPUTS.index(k) + 1) * n)
                                     for k in FUSED_SIGNALS])
        self.DeclareContinuousState(3 * n + 2)
        self.DeclareStateOutputPort("closed_loop_state", ContinuousStateIndex(0))
        self.DeclareVectorOutputPort("signals", len(FUSED_SIGNALS) * n, self._calc_signals,
                                     prerequisites_of_calc={self.time_ticket(),
                                                            self.xc_ticket()})

    def _call(self, context: Context, accepted: bool) -> None:
        """One compiled call into the buffers; raises on a bad state (_raise_for)."""
        t = context.get_time()
        code = self._closed_loop(t, context.get_continuous_state_vector().CopyToVector())
        if code != -1:
            _raise_for(code, t, self._buf, self.P, accepted=accepted)

    def DoCalcTimeDerivatives(self, context: Context, derivatives) -> None:  # noqa: N802
        """The loop's vector field: (1) with (2), (41), (24), (42), (43).

        The hot path of the default run: :meth:`_call` inlined (docs/performance.md).
        """
        t = context.get_time()
        xdot = self._xdot
        code = self._closed_loop(t, context.get_continuous_state_vector().CopyToVector())
        if code != -1:
            _raise_for(code, t, self._buf, self.P, accepted=False)
        derivatives.SetFromVector(xdot)

    def _calc_signals(self, context: Context, output: BasicVector) -> None:
        # Logged at every sample, so this is where an accepted bad state stops the run.
        self._call(context, accepted=True)
        output.SetFromVector(self._buf[self._pick])
