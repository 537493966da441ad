"""M(q), C(q, q') w and G(q) of eq. (1) for any arm in a MultibodyPlant.

The model-based baselines (:mod:`drake_fxt.systems.baselines`) need the terms of
eq. (1), ``M(q) q'' + C(q, q') q' + G(q) = tau``, of whatever arm the config's
``scenario.model`` names, not only the closed form of the paper's 2-link arm
(:mod:`drake_fxt.math.plant_model`).  :class:`ModelDynamics` reads them off a
finalized MultibodyPlant, NumPy in and NumPy out, and :func:`model_plant` builds
the nominal model every baseline uses from the config's model file.

Mass matrix and gravity come from Drake directly (``CalcMassMatrix``;
``CalcGravityGeneralizedForces`` returns the generalized force of gravity, which
is ``-G(q)`` in the sign convention of eq. (1)).  The product C(q, v) w with a
vector w other than v has no Drake call; it follows from Drake's bias term
``b(q, v) = C(q, v) v`` by the polarization identity derived in
:meth:`ModelDynamics.coriolis_times`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context

if TYPE_CHECKING:
    from ..config import Config

Array = NDArray[np.float64]


class ModelDynamics:
    """The terms M(q), C(q, q') w and G(q) of eq. (1) of a MultibodyPlant arm.

    Every generalized position of ``plant`` is a controlled joint angle with
    q' = v (revolute or prismatic joints only: ``num_positions() ==
    num_velocities()``), in the plant's own order (the order of its ``state``
    output port).  The inertial parameters are those of ``context`` (e.g. a
    model mass scale written by :func:`drake_fxt.plant.arm.apply_mismatch`).
    The methods work on a private clone of ``context``: they leave the caller's
    context unchanged and depend on their arguments only.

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

    Raises
    ------
    ValueError
        ``plant`` is not finalized, or its positions are not its velocities
        (a quaternion floating base, or a ball joint).

    Notes
    -----
    Joint damping is not part of C: Drake's ``CalcBiasTerm`` leaves it out, and
    applies ``-damping q'`` among the plant's forces instead (checked in
    ``tests/test_baselines.py``).  A model with damping therefore has dynamics
    ``M q'' + C q' + G + D q' = tau`` of which this class gives M, C and G only.
    """

    def __init__(self, plant: MultibodyPlant, context: Context | None = None) -> None:
        if not plant.is_finalized():
            raise ValueError("ModelDynamics needs a finalized MultibodyPlant")
        if plant.num_positions() != plant.num_velocities():
            raise ValueError(
                f"ModelDynamics needs q' = v (revolute or prismatic joints only); the plant "
                f"has {plant.num_positions()} positions but {plant.num_velocities()} "
                f"velocities (a floating base or a ball joint)")
        self.plant = plant
        self.n = plant.num_positions()
        self._ctx = (plant.CreateDefaultContext() if context is None else context).Clone()

    def _q(self, q: ArrayLike) -> None:
        self.plant.SetPositions(self._ctx, np.asarray(q, float))

    def _bias_at_set_q(self, v: Array) -> Array:
        self.plant.SetVelocities(self._ctx, v)
        return self.plant.CalcBiasTerm(self._ctx)

    def _coriolis_at_set_q(self, v: Array, w: Array) -> Array:
        return 0.25 * (self._bias_at_set_q(v + w) - self._bias_at_set_q(v - w))

    def mass_matrix(self, q: ArrayLike) -> Array:
        """M(q) of eq. (1), shape (n, n)."""
        self._q(q)
        return self.plant.CalcMassMatrix(self._ctx)

    def gravity(self, q: ArrayLike) -> Array:
        """G(q) of eq. (1): minus Drake's generalized force of gravity."""
        self._q(q)
        return -self.plant.CalcGravityGeneralizedForces(self._ctx)

    def bias(self, q: ArrayLike, v: ArrayLike) -> Array:
        """Drake's bias term ``b(q, v) = C(q, v) v`` (Coriolis, centrifugal, gyroscopic)."""
        self._q(q)
        return self._bias_at_set_q(np.asarray(v, float))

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
        Section 4 is (``tests/test_baselines.py`` checks both).

        Assumes that ``b`` is quadratic in v, i.e. Drake's bias term holds only
        Coriolis, centrifugal and gyroscopic terms.  It does for a
        MultibodyPlant: ``CalcBiasTerm`` is the inverse dynamics at zero
        acceleration with no applied force, so gravity, joint damping and other
        force elements are not in it.
        """
        self._q(q)
        return self._coriolis_at_set_q(np.asarray(v, float), np.asarray(w, float))

    def __call__(self, q: ArrayLike, qdot: ArrayLike,
                 w: ArrayLike) -> tuple[Array, Array, Array]:
        """``(M(q), C(q, qdot) w, G(q))``, setting q once."""
        self._q(q)
        M = self.plant.CalcMassMatrix(self._ctx)
        G = -self.plant.CalcGravityGeneralizedForces(self._ctx)
        return M, self._coriolis_at_set_q(np.asarray(qdot, float), np.asarray(w, float)), G


def model_dynamics(plant: MultibodyPlant, context: Context | None = None) -> ModelDynamics:
    """:class:`ModelDynamics` of ``plant`` with the parameters of ``context``."""
    return ModelDynamics(plant, context)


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
    from .arm import simulated_arm

    if not (np.isfinite(mass_scale) and mass_scale > 0):
        raise ValueError(f"model mass scale: expected a positive finite number, got "
                         f"{mass_scale!r}")
    arm, ctx = simulated_arm(config.scenario.model, [float(mass_scale)], 0.0)
    return arm.plant, ctx
