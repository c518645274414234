"""Facts about one design, read off the compiled MuJoCo model (not re-derived)."""

from __future__ import annotations

import mujoco
import numpy as np

from wow_orin_description.mjcf import ModelOptions, build_mjcf
from wow_orin_description.robot import RobotSpec, check_design, load_robot


def _geom_top(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> float:
    """Highest world z of a geom (boxes by their corners, capsules/cylinders by their caps)."""
    size, pos, mat = m.geom_size[g], d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
    t = m.geom_type[g]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return float((pos + (corners * size) @ mat.T)[:, 2].max())
    if t in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        half = abs(mat[2, 2]) * size[1]
        radius = size[0] if t == mujoco.mjtGeom.mjGEOM_CAPSULE else size[0] * np.hypot(mat[2, 0], mat[2, 1])
        return float(pos[2] + half + radius)
    if t == mujoco.mjtGeom.mjGEOM_PLANE:
        return -np.inf
    return float(pos[2] + m.geom_rbound[g])


def design_summary(thigh: float, shin: float, options: ModelOptions | None = None,
                   spec: RobotSpec | None = None) -> dict:
    spec = spec or load_robot()
    thigh, shin = check_design(thigh, shin, spec.design_space)
    m = mujoco.MjModel.from_xml_string(build_mjcf(thigh, shin, options, spec))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    names = [m.body(i).name for i in range(m.nbody)]
    leg = sum(m.body_mass[i] for i, n in enumerate(names) if n.startswith("left_"))
    hinges = [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    return {
        "thigh_m": thigh,
        "shin_m": shin,
        "total_mass_kg": round(float(m.body_mass.sum()), 4),
        "leg_mass_kg": round(float(leg), 4),
        "standing_height_m": round(max(_geom_top(m, d, g) for g in range(m.ngeom)), 4),
        "base_height_m": round(float(d.qpos[2]), 4),
        "n_actuators": int(m.nu),
        "n_hinge_joints": len(hinges),
        "coupled_joints": [spec.roll_joint.name, spec.coupled_joint],
        "joints": [
            {"name": j.name, "lower": j.lower, "upper": j.upper, "torque_limit_nm": j.torque_limit,
             "velocity_limit_rad_s": j.velocity_limit, "transmission_ratio": j.transmission_ratio,
             "default": round(q, 4)}
            for j, q in zip(spec.joints, spec.default_pose(thigh, shin), strict=True)
        ],
    }
