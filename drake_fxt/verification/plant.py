"""The arm's dynamics (1) read off a MultibodyPlant, for the checks that rebuild the loop.

The closed-loop derivatives along a run (:func:`~.trajectory.derivatives`) and,
through them, the lumped uncertainty f(Z) of the RBF fit (15) need the plant's
``M(q)``, ``C(q, qdot) qdot`` and ``G(q)`` of eq. (1).  They come from the
MultibodyPlant of the run's model (``scenario.model``), built once per
:func:`~.report.verify` call with the run's ``scenario.plant_mismatch`` written
into its context (:func:`drake_fxt.plant.arm.simulated_arm`), so a mismatched
run is checked against the arm that was simulated.  The plant applies the
model's viscous joint damping (the Panda's URDF gives 0.003 N m s/rad), which
is not part of (1); it is added here as ``D qdot``, as in the simulated plant:

    M(q) qddot + C(q, qdot) qdot + G(q) + D qdot = B tau,

with ``B`` the map from the n joint torques to the plant's generalized forces
(the identity for the shipped arms).  On the paper's arm this equals the closed
form of :mod:`drake_fxt.math.plant_model` to rounding (tests/test_verification.py).

A run folder whose plant was built in Python (its ``scenario.model.file`` starts
with :data:`PYTHON_SCHEME`) cannot be rebuilt; :func:`model_dynamics` then says
so, and the user can pass the plant to :func:`~.report.verify`.

M, C qdot and G are :class:`drake_fxt.plant.dynamics.ModelDynamics` (the terms the
model-based baselines use), read in the order of the controlled joints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ForceElementIndex

from ..config import Config
from ..plant.dynamics import ModelDynamics
from ..plant.model import PYTHON_SCHEME

#: Why a check that needs the model does not apply to such a run.
PYTHON_PLANT = "the plant was built in Python; pass plant= to verify()"


@dataclass(eq=False)
class PlantDynamics:
    """``M(q)``, ``C(q, qdot) qdot``, ``G(q)`` and ``D qdot`` of a plant, in joint order.

    Attributes
    ----------
    plant : MultibodyPlant
        The finalized continuous plant.
    context : Context
        A clone of the context it was given: the plant's parameters (the
        simulated arm's masses and payload, the damping).
    model : ModelDynamics
        Its M, C qdot and G in the plant's order, with those parameters.
    position_indices, velocity_indices : numpy.ndarray
        Where joint i's angle is in the plant's q and its rate in the plant's v.
    B : numpy.ndarray
        Shape (n, n): the generalized forces on the n joints per unit joint torque.
    damping : numpy.ndarray
        The joints' viscous damping (N m s/rad), from the context.
    effort_limits : numpy.ndarray
        The actuators' effort limits in joint order (N m; ``inf`` where none is known).
    source : str
        What the plant is, for the report.
    """

    plant: MultibodyPlant
    context: Any
    model: ModelDynamics
    position_indices: np.ndarray
    velocity_indices: np.ndarray
    B: np.ndarray
    damping: np.ndarray
    effort_limits: np.ndarray
    source: str

    @property
    def n(self) -> int:
        """The number of controlled joints."""
        return len(self.velocity_indices)

    def terms(self, q: np.ndarray, qdot: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M(q), C(q, qdot) qdot, G(q))`` of (1) in joint order.

        :class:`~drake_fxt.plant.dynamics.ModelDynamics`: Drake's
        ``CalcMassMatrix``, bias term and minus ``CalcGravityGeneralizedForces``.
        """
        x = np.empty(self.plant.num_positions())
        x[self.position_indices] = q
        v = np.empty(self.plant.num_velocities())
        v[self.velocity_indices] = qdot
        vi = self.velocity_indices
        return (self.model.mass_matrix(x)[np.ix_(vi, vi)], self.model.bias(x, v)[vi],
                self.model.gravity(x)[vi])

    def forward_dynamics(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray
                         ) -> np.ndarray:
        """The accelerations solving ``M qddot + C qdot + G + D qdot = B tau`` (1)."""
        M, Cv, G = self.terms(q, qdot)
        return np.linalg.solve(M, self.B @ np.asarray(tau, float) - Cv - G
                               - self.damping * np.asarray(qdot, float))


def _damping(plant: MultibodyPlant, context: Any) -> np.ndarray:
    """Every velocity's viscous damping coefficient, from ``context`` (plant order)."""
    d = np.zeros(plant.num_velocities())
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.num_velocities():
            k = joint.velocity_start()
            d[k:k + joint.num_velocities()] = joint.GetDampingVector(context)
    return d


def _effort_limits(plant: MultibodyPlant) -> np.ndarray:
    """The actuators' effort limits in actuator order (``inf`` where none)."""
    return np.array([plant.get_joint_actuator(a).effort_limit()
                     for a in plant.GetJointActuatorIndices()], float)


class UnsupportedPlantError(ValueError):
    """A plant whose dynamics are not of the form (1) plus joint damping."""


def _check_forces(plant: MultibodyPlant, what: str) -> None:
    """Refuse a plant with force elements other than gravity, which (1) does not have."""
    kinds = [type(plant.get_force_element(ForceElementIndex(k))).__name__
             for k in range(plant.num_force_elements())]
    others = [k for k in kinds if k != "UniformGravityFieldElement"]
    if others:
        raise UnsupportedPlantError(
            f"{what} has force elements besides gravity ({', '.join(others)}); the checks "
            "rebuild eq. (1) from M, C, G and the joint damping only")


def from_arm(arm: Any, context: Any | None = None, source: str = "") -> PlantDynamics:
    """:class:`PlantDynamics` of an :class:`~drake_fxt.plant.model.Arm`.

    ``context`` (default: a new one) holds the plant's parameters; it is cloned.
    """
    plant = arm.plant
    _check_forces(plant, f"model {arm.file}")
    ctx = (plant.CreateDefaultContext() if context is None else context).Clone()
    vi = np.asarray(arm.velocity_indices, int)
    B = (plant.MakeActuationMatrix() @ arm.actuation_matrix)[vi]
    return PlantDynamics(plant=plant, context=ctx, model=ModelDynamics(plant, ctx),
                         position_indices=np.asarray(arm.position_indices, int),
                         velocity_indices=vi, B=B, damping=_damping(plant, ctx)[vi],
                         effort_limits=np.asarray(arm.effort_limits, float),
                         source=source or f"model {arm.file.name}")


def from_plant(plant: MultibodyPlant, n: int, context: Any | None = None) -> PlantDynamics:
    """:class:`PlantDynamics` of a plant whose q, v and actuation are the n joints, in order.

    This is the plant a user wires in Python: its state is ``[q; qdot]`` of the
    n controlled joints and its actuation input takes their n torques.
    ``context`` (default: a new one) holds the plant's parameters, e.g. the
    plant's own context in the run's diagram; it is cloned.

    Raises
    ------
    ValueError
        The plant is not finalized, is discrete, or does not have n positions,
        n velocities and n actuators; naming the parameter ``plant``.
    UnsupportedPlantError
        The plant has force elements besides gravity.
    """
    if not plant.is_finalized():
        raise ValueError("plant: the MultibodyPlant passed to verify() must be finalized")
    if plant.time_step() != 0.0:
        raise ValueError(f"plant: must be continuous (time_step 0), got time_step "
                         f"{plant.time_step()}")
    sizes = (plant.num_positions(), plant.num_velocities(), plant.num_actuated_dofs())
    if sizes != (n, n, n):
        raise ValueError(f"plant: has {sizes[0]} positions, {sizes[1]} velocities and "
                         f"{sizes[2]} actuated dofs, but the run has {n} joints; pass a plant "
                         "whose q, v and actuation are the run's joints")
    _check_forces(plant, "plant")
    ctx = (plant.CreateDefaultContext() if context is None else context).Clone()
    return PlantDynamics(plant=plant, context=ctx, model=ModelDynamics(plant, ctx),
                         position_indices=np.arange(n),
                         velocity_indices=np.arange(n), B=plant.MakeActuationMatrix(),
                         damping=_damping(plant, ctx), effort_limits=_effort_limits(plant),
                         source="the plant passed to verify()")


def model_dynamics(cfg: Config, n: int, plant: Any = None, plant_context: Any = None
                   ) -> tuple[PlantDynamics | None, str | None]:
    """The simulated arm's dynamics for a run of ``cfg``, or the reason there are none.

    Parameters
    ----------
    cfg : Config
        The run's config.
    n : int
        The run's number of joints.
    plant : MultibodyPlant or Arm, optional
        The run's plant, for a run whose plant was built in Python; default:
        the MultibodyPlant of ``cfg.scenario.model`` with
        ``cfg.scenario.plant_mismatch`` applied.
    plant_context : Context, optional
        A context of ``plant`` holding its parameters (default: a new one).

    Returns
    -------
    (PlantDynamics or None, str or None)
        The dynamics, or None and the reason, as the report prints it after
        "not applicable: ": :data:`PYTHON_PLANT`, the model's load error, or
        :class:`UnsupportedPlantError`'s message.

    Raises
    ------
    ValueError
        ``plant`` does not fit the run (:func:`from_plant`).
    """
    from ..plant.model import ModelError

    try:
        if plant is not None:
            if hasattr(plant, "position_indices"):  # an Arm of drake_fxt.plant.model
                return from_arm(plant, plant_context, "the arm passed to verify()"), None
            return from_plant(plant, n, plant_context), None
        model = cfg.scenario.model
        if model.file.startswith(PYTHON_SCHEME):
            return None, PYTHON_PLANT
        from ..plant.arm import simulated_arm

        pm = cfg.scenario.plant_mismatch
        try:
            arm, ctx = simulated_arm(model, pm.link_mass_scale, pm.payload_mass)
        except ModelError as e:
            return None, f"the model could not be loaded: {e}"
        scaled = any(x != 1.0 for x in pm.link_mass_scale) or pm.payload_mass != 0.0
        mismatch = (f"link_mass_scale {list(pm.link_mass_scale)}, payload_mass "
                    f"{pm.payload_mass:g} kg" if scaled else "none")
        return from_arm(arm, ctx, f"model {arm.file.name} (scenario.plant_mismatch: "
                                  f"{mismatch})"), None
    except UnsupportedPlantError as e:
        return None, str(e)


def saturation_bound(cfg: Config, dynamics: PlantDynamics) -> np.ndarray:
    """The bound of (2) per joint: ``scenario.u_max``, or (``model``) the plant's effort limits.

    Raises
    ------
    ValueError
        ``scenario.u_max`` is ``model`` and the plant gives no finite limit for
        some joints (a plant built in Python whose limits were removed).
    """
    n = dynamics.n
    if cfg.scenario.u_max:
        return np.broadcast_to(np.asarray(cfg.scenario.u_max, float), (n,)).copy()
    lim = np.asarray(dynamics.effort_limits, float)
    if lim.shape != (n,) or not np.all(np.isfinite(lim)):
        raise ValueError(f"scenario.u_max: model, but {dynamics.source} gives the effort "
                         f"limits {lim.tolist()}; give scenario.u_max in the config")
    return lim
