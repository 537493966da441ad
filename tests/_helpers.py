"""Helpers shared by the test modules (imported as ``_helpers``; pytest puts tests/ on the path)."""

import pytest


def feedthrough(system):
    """``{(input name, output name): HasDirectFeedthrough}`` for every port pair."""
    return {(system.get_input_port(i).get_name(), system.get_output_port(j).get_name()):
            system.HasDirectFeedthrough(i, j)
            for i in range(system.num_input_ports())
            for j in range(system.num_output_ports())}


def installed(name: str) -> bool:
    """Whether the Python distribution ``name`` is installed."""
    from importlib import metadata

    try:
        metadata.distribution(name)
    except metadata.PackageNotFoundError:
        return False
    return True


#: Skip a test that needs a robot model of the optional ``models`` extra.
needs_models = pytest.mark.skipif(not installed("example-robot-data"),
                                  reason="needs the models extra: pip install -e '.[models]'")


def panda_model():
    """The Panda arm of example-robot-data as a ``ModelConfig``: 7 joints, fingers fixed.

    Returns
    -------
    drake_fxt.plant.model.ModelConfig
        A new one on each call: actuators added, no collision geometry.
    """
    from drake_fxt.plant.model import ModelConfig

    return ModelConfig(
        file="package://example-robot-data/robots/panda_description/urdf/panda.urdf",
        package_map={"example-robot-data": "example-robot-data"},
        base_frame="panda_link0",
        joints=[f"panda_joint{i}" for i in range(1, 8)],
        fixed_joints={"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
        add_actuators=True,
        collision=False,
    )

