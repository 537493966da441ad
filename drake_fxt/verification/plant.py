"""The run's arm dynamics (1), for the checks that rebuild the loop.

The closed-loop derivatives along a run (:func:`~.trajectory.derivatives`) and,
through them, the lumped uncertainty f(Z) of the RBF fit (15) need the plant's
forward dynamics

    M(q) qddot + C(q, qdot) qdot + G(q) + D qdot = B tau,

with the model's viscous joint damping D (the Panda's URDF gives 0.003
N m s/rad) applied as the simulated plant applies it, and ``B`` the map from
the n joint torques to the plant's generalized forces (the identity for the
shipped arms).  They are :class:`drake_fxt.plant.dynamics.ArmDynamics` of the
MultibodyPlant of the run's model (``scenario.model``), built once per
:func:`~.report.verify` call with the run's ``scenario.plant_mismatch`` written
into its context (:func:`drake_fxt.plant.arm.simulated_arm`), so a mismatched
run is checked against the arm that was simulated.  Plants with force elements
other than gravity, which (1) does not have, are refused.

A run folder whose plant was built in Python (its ``scenario.model.file`` starts
with :data:`PYTHON_SCHEME`) cannot be rebuilt; :func:`model_dynamics` then says
so, and the user can pass the plant to :func:`~.report.verify`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ForceElementIndex

from ..config import Config
from ..plant.arm import simulated_arm
from ..plant.dynamics import ArmDynamics
from ..plant.model import PYTHON_SCHEME, ModelError

#: Why a check that needs the model does not apply to such a run.
PYTHON_PLANT = "the plant was built in Python; pass plant= to verify()"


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


def from_arm(arm: Any, context: Any | None = None, source: str = "") -> ArmDynamics:
    """:meth:`ArmDynamics.of_arm` of an :class:`~drake_fxt.plant.model.Arm` the checks accept.

    ``context`` (default: a new one) holds the plant's parameters; it is cloned.

    Raises
    ------
    UnsupportedPlantError
        The plant has force elements besides gravity.
    """
    _check_forces(arm.plant, f"model {arm.file}")
    return ArmDynamics.of_arm(arm, context, source)


def from_plant(plant: MultibodyPlant, n: int, context: Any | None = None) -> ArmDynamics:
    """:class:`ArmDynamics` of a plant whose q, v and actuation are the n joints, in order.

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
    return ArmDynamics(plant, context, source="the plant passed to verify()")


def model_dynamics(cfg: Config, n: int, plant: Any = None, plant_context: Any = None
                   ) -> tuple[ArmDynamics | None, str | None]:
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
    (ArmDynamics or None, str or None)
        The dynamics, or None and the reason, as the report prints it after
        "not applicable: ": :data:`PYTHON_PLANT`, the model's load error, or
        :class:`UnsupportedPlantError`'s message.

    Raises
    ------
    ValueError
        ``plant`` does not fit the run (:func:`from_plant`).
    """
    try:
        if plant is not None:
            if hasattr(plant, "position_indices"):  # an Arm of drake_fxt.plant.model
                return from_arm(plant, plant_context, "the arm passed to verify()"), None
            return from_plant(plant, n, plant_context), None
        model = cfg.scenario.model
        if model.file.startswith(PYTHON_SCHEME):
            return None, PYTHON_PLANT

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


def saturation_bound(cfg: Config, dynamics: ArmDynamics) -> np.ndarray:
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
