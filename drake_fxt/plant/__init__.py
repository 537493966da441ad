"""The manipulator: model files and the loader."""

from .arm import ARM_MODEL, add_arm, make_arm_plant

__all__ = ["ARM_MODEL", "add_arm", "make_arm_plant"]
