"""Wow Orin robot description: the joint table, masses and the parametric MJCF/URDF."""

from wow_orin_description.robot import (
    DesignError,
    JointSpec,
    RobotSpec,
    check_design,
    load_robot,
)

__all__ = ["DesignError", "JointSpec", "RobotSpec", "check_design", "load_robot"]
