"""M(q), C(q, q') w, G(q) and the joint damping of eq. (1) for any arm in a MultibodyPlant.

One object, :class:`ArmDynamics`, gives the terms of

    M(q) q'' + C(q, q') q' + G(q) + D q' = B tau

for whatever arm the config's ``scenario.model`` names: the model-based
baselines (:mod:`drake_fxt.systems.baselines`) read M, C w and G off it, the
checks of :mod:`drake_fxt.verification` its forward dynamics, and the sweep's
feasibility column its G.  :func:`model_plant` builds the nominal model every
baseline uses from the config's model file.

Mass matrix and gravity come from Drake directly (``CalcMassMatrix``;
``CalcGravityGeneralizedForces`` returns the generalized force of gravity, which
is ``-G(q)`` in the sign convention of eq. (1)).  The product C(q, v) w with a
vector w other than v has no Drake call; it follows from Drake's bias term
``b(q, v) = C(q, v) v`` by the polarization identity derived in
:meth:`ArmDynamics.coriolis_times`.  The viscous joint damping D is not part of
C (Drake's ``CalcBiasTerm`` leaves it out and applies ``-D q'`` among the
plant's forces); it is :attr:`ArmDynamics.damping`, and only
:meth:`ArmDynamics.forward_dynamics` applies it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context

from .arm import simulated_arm

if TYPE_CHECKING:
    from ..config import Config

Array = NDArray[np.float64]


class ArmDynamics:
    """The terms M(q), C(q, q') w, G(q) and D of eq. (1) of a MultibodyPlant arm.

    Every generalized position of ``plant`` is a joint angle with q' = v
    (revolute or prismatic joints only: ``num_positions() ==
    num_velocities()``).  The methods take and return joint-order vectors:
    joint i's angle is ``q[position_indices[i]]`` of the plant and its rate
    ``v[velocity_indices[i]]`` (default: the plant's own order).  The inertial
    parameters and the damping are those of ``context`` (e.g. a mass scale
    written by :func:`drake_fxt.plant.arm.apply_mismatch`).  The methods work on
    a private clone of ``context``: they leave the caller's context unchanged
    and depend on their arguments only.  That clone is one per object, so one
    object is not for use from two threads at once (give each thread its own).

    Calling the object, ``dynamics(q, qdot, w)``, returns ``(M(q), C(q, qdot) w,
    G(q))``: the form :func:`drake_fxt.math.baselines.sliding_mode_boundary_layer`
    and :func:`drake_fxt.math.baselines.computed_torque` take.

    Parameters
    ----------
    plant : MultibodyPlant
        A finalized plant holding the arm.
    context : Context, optional
        A context of ``plant`` with the model's parameters.  Default: the
        plant's default context (the model file's parameters).
    position_indices, velocity_indices : array_like of int, optional
        Where joint i's angle is in the plant's q and its rate in the plant's v;
        together they must cover the plant's q and v.  Default: the plant's order.
    B : array_like, optional
        Shape (n, n): the generalized forces on the n joints per unit joint
        torque.  Default: the plant's actuation matrix in joint order.
    effort_limits : array_like, optional
        The actuators' effort limits in joint order (N m; ``inf`` where none).
        Default: the plant's actuators' limits, in actuator order.
    source : str
        What the plant is, for reports.

    Attributes
    ----------
    plant, n, position_indices, velocity_indices, B, effort_limits, source
        As given.
    context : Context
        A clone of ``context``: the plant's parameters (the methods do not change it).
    damping : numpy.ndarray
        The joints' viscous damping D (N m s/rad), from ``context``, joint order.

    Raises
    ------
    ValueError
        ``plant`` is not finalized, or its positions are not its velocities
        (a quaternion floating base, or a ball joint).
    """

    def __init__(self, plant: MultibodyPlant, context: Context | None = None, *,
                 position_indices: ArrayLike | None = None,
                 velocity_indices: ArrayLike | None = None, B: ArrayLike | None = None,
                 effort_limits: ArrayLike | None = None, source: str = "the plant") -> None:
        if not plant.is_finalized():
            raise ValueError("ArmDynamics needs a finalized MultibodyPlant")
        if plant.num_positions() != plant.num_velocities():
            raise ValueError(
                f"ArmDynamics needs q' = v (revolute or prismatic joints only); the plant "
                f"has {plant.num_positions()} positions but {plant.num_velocities()} "
                f"velocities (a floating base or a ball joint)")
        whole = np.arange(plant.num_positions())
        self.plant = plant
        self.context = (plant.CreateDefaultContext() if context is None else context).Clone()
        self._ctx = self.context.Clone()  # the methods' scratch q and v
        self.position_indices = (whole if position_indices is None
                                 else np.asarray(position_indices, int))
        self.velocity_indices = vi = (whole if velocity_indices is None
                                      else np.asarray(velocity_indices, int))
        self.n = len(vi)
        #: whether joint order is the plant's own order (no reordering needed)
        self._plant_order = (np.array_equal(self.position_indices, whole)
                             and np.array_equal(vi, whole))
        self.B = np.asarray(plant.MakeActuationMatrix()[vi] if B is None else B, float)
        self.damping = _damping(plant, self.context)[vi]
        self.effort_limits = np.asarray(_effort_limits(plant) if effort_limits is None
                                        else effort_limits, float)
        self.source = source

    @classmethod
    def of_arm(cls, arm: Any, context: Context | None = None, source: str = "") -> ArmDynamics:
        """The dynamics of an :class:`~drake_fxt.plant.model.Arm`, in its joint order.

        ``context`` (default: a new one) holds the plant's parameters; it is cloned.
        """
        vi = np.asarray(arm.velocity_indices, int)
        return cls(arm.plant, context, position_indices=arm.position_indices,
                   velocity_indices=vi, B=(arm.plant.MakeActuationMatrix()
                                           @ arm.actuation_matrix)[vi],
                   effort_limits=arm.effort_limits, source=source or f"model {arm.file.name}")

    def _set_q(self, q: ArrayLike) -> None:
        q = np.asarray(q, float)
        if not self._plant_order:
            x = np.empty(self.plant.num_positions())
            x[self.position_indices] = q
            q = x
        self.plant.SetPositions(self._ctx, q)

    def _plant_v(self, v: ArrayLike) -> Array:
        v = np.asarray(v, float)
        if self._plant_order:
            return v
        out = np.empty(self.plant.num_velocities())
        out[self.velocity_indices] = v
        return out

    def _joints(self, f: Array) -> Array:
        return f if self._plant_order else f[self.velocity_indices]

    def _mass_at_set_q(self) -> Array:
        M = self.plant.CalcMassMatrix(self._ctx)
        if self._plant_order:
            return M
        return M[np.ix_(self.velocity_indices, self.velocity_indices)]

    def _gravity_at_set_q(self) -> Array:
        return self._joints(-self.plant.CalcGravityGeneralizedForces(self._ctx))

    def _bias_at_set_q(self, v: Array) -> Array:
        """b(q, v) in the plant's order, for v in the plant's order."""
        self.plant.SetVelocities(self._ctx, v)
        return self.plant.CalcBiasTerm(self._ctx)

    def _coriolis_at_set_q(self, v: ArrayLike, w: ArrayLike) -> Array:
        v, w = self._plant_v(v), self._plant_v(w)
        return self._joints(0.25 * (self._bias_at_set_q(v + w) - self._bias_at_set_q(v - w)))

    def mass_matrix(self, q: ArrayLike) -> Array:
        """M(q) of eq. (1), shape (n, n)."""
        self._set_q(q)
        return self._mass_at_set_q()

    def gravity(self, q: ArrayLike) -> Array:
        """G(q) of eq. (1): minus Drake's generalized force of gravity."""
        self._set_q(q)
        return self._gravity_at_set_q()

    def bias(self, q: ArrayLike, v: ArrayLike) -> Array:
        """Drake's bias term ``b(q, v) = C(q, v) v`` (Coriolis, centrifugal, gyroscopic)."""
        self._set_q(q)
        return self._joints(self._bias_at_set_q(self._plant_v(v)))

    def coriolis_times(self, q: ArrayLike, v: ArrayLike, w: ArrayLike) -> Array:
        r"""``C(q, v) w`` with the Christoffel-form C of eq. (1), for any vector w.

        With the Christoffel symbols of the first kind,

        .. math::

            \Gamma_{ijk}(q) = \tfrac12 \left(\partial_k M_{ij} + \partial_j M_{ik}
                                             - \partial_i M_{jk}\right),
            \qquad C_{ij}(q, v) = \sum_k \Gamma_{ijk}(q) v_k ,

        the map ``B(v, w)_i = sum_jk Gamma_ijk v_j w_k`` is bilinear and, since
        ``Gamma_ijk = Gamma_ikj``, symmetric.  Hence ``C(q, v) w = B(w, v) =
        B(v, w)`` and Drake's bias term is the quadratic form ``b(v) = C(q, v) v
        = B(v, v)``.  Expanding ``b(v + w) - b(v - w)``, the ``B(v, v)`` and
        ``B(w, w)`` terms cancel and the cross terms add, so

        .. math::

            C(q, v)\, w = \tfrac14 \left( b(q, v + w) - b(q, v - w) \right).

        The Christoffel form is the factorization of ``b`` for which
        ``M' - 2C`` is skew-symmetric, the one the paper's closed form of
        Section 4 is.

        Assumes that ``b`` is quadratic in v, i.e. Drake's bias term holds only
        Coriolis, centrifugal and gyroscopic terms.  It does for a
        MultibodyPlant: ``CalcBiasTerm`` is the inverse dynamics at zero
        acceleration with no applied force, so gravity, joint damping and other
        force elements are not in it.
        """
        self._set_q(q)
        return self._coriolis_at_set_q(v, w)

    def __call__(self, q: ArrayLike, qdot: ArrayLike,
                 w: ArrayLike) -> tuple[Array, Array, Array]:
        """``(M(q), C(q, qdot) w, G(q))``, setting q once."""
        self._set_q(q)
        M, G = self._mass_at_set_q(), self._gravity_at_set_q()
        return M, self._coriolis_at_set_q(qdot, w), G

    def terms(self, q: ArrayLike, qdot: ArrayLike) -> tuple[Array, Array, Array]:
        """``(M(q), C(q, qdot) qdot, G(q))`` of (1), setting q once."""
        M = self.mass_matrix(q)
        return M, self._joints(self._bias_at_set_q(self._plant_v(qdot))), self._gravity_at_set_q()

    def forward_dynamics(self, q: ArrayLike, qdot: ArrayLike, tau: ArrayLike) -> Array:
        """The accelerations solving ``M qddot + C qdot + G + D qdot = B tau`` (1)."""
        M, Cv, G = self.terms(q, qdot)
        return np.linalg.solve(M, self.B @ np.asarray(tau, float) - Cv - G
                               - self.damping * np.asarray(qdot, float))


def _damping(plant: MultibodyPlant, context: Context) -> Array:
    """Every velocity's viscous damping coefficient, from ``context`` (plant order)."""
    d = np.zeros(plant.num_velocities())
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.num_velocities():
            k = joint.velocity_start()
            d[k:k + joint.num_velocities()] = joint.GetDampingVector(context)
    return d


def _effort_limits(plant: MultibodyPlant) -> Array:
    """The actuators' effort limits in actuator order (``inf`` where none)."""
    return np.array([plant.get_joint_actuator(a).effort_limit()
                     for a in plant.GetJointActuatorIndices()], float)


def model_plant(config: Config, mass_scale: float = 1.0) -> tuple[MultibodyPlant, Context]:
    """The baselines' internal model of the arm: the config's model file, masses scaled.

    Every model-based baseline (computed torque, PD plus gravity, the sliding
    mode) builds its model here, from the same ``config.scenario.model``.  Every
    body that ``plant_mismatch.link_mass_scale`` scales (the child body of each
    controlled joint, :func:`drake_fxt.plant.arm.mismatch_bodies`) has its mass
    and rotational inertia scaled by ``mass_scale``; no payload.  The simulated
    plant's ``scenario.plant_mismatch`` is not applied: the controllers know the
    nominal arm (scaled by their own ``model_mass_scale``), not the true one.

    Parameters
    ----------
    config : drake_fxt.config.Config
        A loaded config (its ``scenario.model`` resolved to absolute paths).
    mass_scale : float
        The model mass scale, e.g. ``controller.computed_torque.model_mass_scale``;
        1 for the nominal model.

    Returns
    -------
    (MultibodyPlant, Context)
        A stand-alone finalized plant of the model and a context holding the
        scaled parameters.

    Raises
    ------
    ValueError
        ``mass_scale`` is not a positive finite number.
    """
    if not (np.isfinite(mass_scale) and mass_scale > 0):
        raise ValueError(f"model mass scale: expected a positive finite number, got "
                         f"{mass_scale!r}")
    arm, ctx = simulated_arm(config.scenario.model, [float(mass_scale)], 0.0)
    return arm.plant, ctx
