"""What the model-based controllers share: their own context of the controller's plant.

The plant is the controller's model of the arm (n actuated joints); a
controller that assumes other masses writes them into its own context, so
the plant itself is never changed.
"""

from __future__ import annotations

from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context

from ..checks import number, vector
from ..plant.arm import set_arm_parameters


def scaled_model_context(plant: MultibodyPlant, mass_scale: float, field: str) -> Context:
    """A context of ``plant`` with the child body of every actuated joint ``mass_scale`` heavier.

    Mass and rotational inertia scale together (the centre of mass is kept),
    as ``scenario.plant_mismatch.link_mass_scale`` does to the simulated arm.
    """
    number(mass_scale, field)
    ctx = plant.CreateDefaultContext()
    if mass_scale != 1.0:
        bodies = tuple(plant.get_joint_actuator(i).joint().child_body().name()
                       for i in plant.GetJointActuatorIndices())
        set_arm_parameters(plant, ctx, [float(mass_scale)], 0.0, bodies=bodies,
                           tip_frame=plant.world_frame().name())
    return ctx


def check_gains(params: object, names: tuple[str, ...], n: int, label: str,
                where: str) -> None:
    """Every gain of ``names`` has n positive finite values."""
    for name in names:
        vector(params, where, name, n, model=label)
