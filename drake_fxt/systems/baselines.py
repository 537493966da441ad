"""LeafSystems of the baseline controllers (the Drake blocks need no wrapper)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, LeafSystem, ValueProducer

from ..math.baselines import (
    error_surface,
    rbf_smc_torque,
    rbf_smc_weights_dot,
    sliding_mode_boundary_layer,
)
from ..math.rbf import rbf_basis, rbf_grid


class GravityCompensation(LeafSystem):
    """Output ``gravity_torque = G(q)`` of a model plant (Drake returns -G, see (1)).

    Input ``plant_state``.  ``model_context`` carries the model's parameters.
    """

    def __init__(self, model: MultibodyPlant, model_context: Context | None = None) -> None:
        super().__init__()
        self._model = model
        self._ctx = model.CreateDefaultContext() if model_context is None else model_context
        n = model.num_positions()
        self.n = n
        self.x_port = self.DeclareVectorInputPort("plant_state", 2 * n)
        self.DeclareVectorOutputPort("gravity_torque", n, self._calc,
                                     prerequisites_of_calc={self.x_port.ticket()})

    def _calc(self, context: Context, output: BasicVector) -> None:
        self._model.SetPositions(self._ctx, self.x_port.Eval(context)[:self.n])
        output.SetFromVector(-self._model.CalcGravityGeneralizedForces(self._ctx))


class _ErrorFeedback(LeafSystem):
    """Inputs ``plant_state`` and ``desired_state``; subclasses declare outputs."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.n = n
        self.x_port = self.DeclareVectorInputPort("plant_state", 2 * n)
        self.d_port = self.DeclareVectorInputPort("desired_state", 3 * n)

    def _inputs(self, context: Context) -> tuple[np.ndarray, ...]:
        n = self.n
        x, d = self.x_port.Eval(context), self.d_port.Eval(context)
        return x[:n], x[n:], d[:n], d[n:2 * n], d[2 * n:]


class SlidingModeController(_ErrorFeedback):
    """Slotine and Li's boundary-layer sliding controller, with the nominal model ``p``.

    Outputs ``commanded_torque`` and ``sliding_surface`` (s = e_dot + Lambda e).
    """

    def __init__(self, Lambda, K, KD, boundary_layer: float, p) -> None:
        super().__init__(len(Lambda))
        self._args = (np.asarray(Lambda, float), np.asarray(K, float), np.asarray(KD, float),
                      float(boundary_layer))
        self._p = np.asarray(p, float)
        deps = {self.x_port.ticket(), self.d_port.ticket()}
        self.DeclareVectorOutputPort("commanded_torque", self.n, self._calc_tau,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("sliding_surface", self.n, self._calc_s,
                                     prerequisites_of_calc=deps)

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        q, qdot, qd, qd_dot, qd_ddot = self._inputs(context)
        output.SetFromVector(sliding_mode_boundary_layer(q, qdot, qd, qd_dot, qd_ddot,
                                                         *self._args, p=self._p))

    def _calc_s(self, context: Context, output: BasicVector) -> None:
        q, qdot, qd, qd_dot, _ = self._inputs(context)
        output.SetFromVector(error_surface(q, qdot, qd, qd_dot, self._args[0]))


class RbfSmcController(_ErrorFeedback):
    """Adaptive RBF sliding mode with a full weight matrix W (continuous state, p x n).

    Joint i uses the Gaussian basis of width ``eta[i]`` on the grid
    ``centers_1d ** (2n)`` with input Z = [q; qdot].  Outputs
    ``commanded_torque`` (depends on state and inputs), ``sliding_surface`` and
    ``weight_norm`` = ||W||_F^2 (state only).
    """

    def __init__(self, Lambda, Kv, Gamma: float, kappa: float, centers_1d, eta) -> None:
        n = len(Lambda)
        super().__init__(n)
        self._Lambda, self._Kv = np.asarray(Lambda, float), np.asarray(Kv, float)
        self._Gamma, self._kappa = float(Gamma), float(kappa)
        self._grid = rbf_grid(centers_1d, 2 * n)
        self._eta = np.asarray(eta, float)
        self.p = self._grid.shape[0]
        self.DeclareContinuousState(self.p * n)
        deps = {self.x_port.ticket(), self.d_port.ticket()}
        # s and phi_i(Z) serve both the torque and W_dot: computed once per context
        self._s_basis = self.DeclareCacheEntry(
            "surface_and_basis",
            ValueProducer(allocate=lambda: AbstractValue.Make(object()),
                          calc=lambda c, v: v.set_value(self._calc_s_and_basis(c))),
            prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("commanded_torque", n, self._calc_tau,
                                     prerequisites_of_calc=deps | {self.xc_ticket()})
        self.DeclareVectorOutputPort("sliding_surface", n, self._calc_s,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort(
            "weight_norm", 1,
            lambda c, o: o.SetAtIndex(0, float(np.sum(c.get_continuous_state_vector()
                                                      .CopyToVector() ** 2))),
            prerequisites_of_calc={self.xc_ticket()})

    def weights(self, context: Context) -> np.ndarray:
        """W as a (p, n) matrix, column i for joint i."""
        return context.get_continuous_state_vector().CopyToVector().reshape(self.n, self.p).T

    def basis(self, q: np.ndarray, qdot: np.ndarray) -> list[np.ndarray]:
        """phi_i(Z) for every joint."""
        Z = np.concatenate([q, qdot])
        return [rbf_basis(Z, self._grid, float(e)) for e in self._eta]

    def _calc_s_and_basis(self, context: Context) -> tuple[np.ndarray, list[np.ndarray]]:
        q, qdot, qd, qd_dot, _ = self._inputs(context)
        return error_surface(q, qdot, qd, qd_dot, self._Lambda), self.basis(q, qdot)

    def _s_and_basis(self, context: Context) -> tuple[np.ndarray, list[np.ndarray]]:
        return self._s_basis.Eval(context)

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        s, basis = self._s_and_basis(context)
        output.SetFromVector(rbf_smc_torque(s, basis, self.weights(context), self._Kv))

    def _calc_s(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._s_and_basis(context)[0])

    def DoCalcTimeDerivatives(self, context: Context, derivatives) -> None:  # noqa: N802
        """W_dot of :func:`drake_fxt.math.baselines.rbf_smc_weights_dot`."""
        s, basis = self._s_and_basis(context)
        Wd = rbf_smc_weights_dot(s, basis, self.weights(context), self._Gamma, self._kappa)
        derivatives.get_mutable_vector().SetFromVector(Wd.T.ravel())
