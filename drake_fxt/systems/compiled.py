"""The paper's controller as one LeafSystem over the compiled chain (docs/performance.md).

:class:`CompiledFixedTimeController` fuses the controller (29)-(41), the
auxiliary system (24), the adaptive laws (42)-(43) and the reference of
Section 4 into one system whose calculations are one call each of
:mod:`drake_fxt.compiled`.  It is the default ``controller.implementation``;
the per-equation systems of :mod:`drake_fxt.systems.paper_systems` are the
``reference`` implementation, and both are tested to produce the same run.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, ContinuousStateIndex, LeafSystem

from ..compiled import OUTPUTS, Trajectory, out_size, pack_params, require_extension
from ..math.control import ControlParams
from .paper_systems import EnvelopeViolationError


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
    :class:`EnvelopeViolationError`, as :class:`FixedTimeController` does.
    """

    def __init__(self, P: ControlParams, trajectory: Trajectory, *, auxiliary: bool = True,
                 adaptation: bool = True) -> None:
        super().__init__()
        self._ext = require_extension()
        self.P = P
        self.n = n = P.n
        self.params = pack_params(P, trajectory, auxiliary=auxiliary, adaptation=adaptation)
        self._buf = np.zeros(out_size(n))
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

    def _evaluate(self, context: Context, u: np.ndarray | None) -> np.ndarray:
        """One compiled call into the shared buffer; raises outside (16)."""
        x = self.state_port.Eval(context)
        t = context.get_time()
        buf = self._buf
        bad = self._ext.evaluate(self.params, t, x,
                                 context.get_continuous_state_vector().CopyToVector(), u, buf)
        if bad >= 0 and np.all(np.isfinite(x)):
            n, P = self.n, self.P
            z1 = buf[OUTPUTS.index("z1") * n + bad]
            sigma = buf[OUTPUTS.index("sigma") * n + bad]
            raise EnvelopeViolationError(t, bad, float(z1), -P.k1[bad] * sigma,
                                         P.k2[bad] * sigma)
        return buf

    def _calc_v(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._evaluate(context, None)[self._v])

    def _calc_s(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._evaluate(context, None)[self._s])

    def DoCalcTimeDerivatives(self, context: Context, derivatives) -> None:  # noqa: N802
        """hbar_dot (24), theta_hat_dot (42), tau_hat_dot (43) in one compiled call."""
        buf = self._evaluate(context, self.u_port.Eval(context))
        derivatives.get_mutable_vector().SetFromVector(buf[self._xdot])

    def evaluate(self, context: Context, with_derivatives: bool = False):
        """Every signal of the chain at ``context``, by name (:func:`drake_fxt.compiled.evaluate`)."""
        from ..compiled import evaluate

        u = self.u_port.Eval(context) if with_derivatives else None
        return evaluate(self.params, context.get_time(), self.state_port.Eval(context),
                        context.get_continuous_state_vector().CopyToVector(), u)
