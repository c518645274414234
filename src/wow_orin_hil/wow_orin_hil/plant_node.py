"""`ros2 run wow_orin_hil hil_plant`: the HIL plant as a node of its own (the launch file's).

Writes the bus map hw_node should use (the driver's wiring, ports -> the plant's ptys) to
`bus_config_out` and links the emulated VN-100's pty at `imu_link`, publishes /clock and
ground-truth /odom after every plant step, and releases the robot from the gantry when
`hardware_mode` first reads active. `wow-orin-hil` runs the same plant inside its own
process instead (it also calibrates, sequences and measures).
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np

from wow_orin_runtime.lifecycle import ParameterError, run_node
from wow_orin_runtime.parameters import Param, ParameterTable

PARAMETERS = ParameterTable([
    Param("bundle", "", str, "design bundle the plant is built for (empty: bundles/wow_orin_serl)"),
    Param("plant_table", "", str, "wiring table YAML (empty: the true one)"),
    Param("bus_config_out", "/tmp/wow_orin_hil_bus.yaml", str, "where the bus map for hw_node is written"),
    Param("imu_link", "/tmp/wow_orin_hil_imu", str, "symlink to the emulated VN-100's pty (imu_node's port)"),
    Param("seed", 0, int, "power-up rotor turns and IMU noise", lo=0),
], read_only_reason="the plant, its ptys and its bus map are built with them at start")

USAGE = PARAMETERS.usage("""usage: hil_plant [--ros-args -p name:=value ...]

The HIL plant: emulated A1 buses and VN-100 on ptys, driven by a MuJoCo Wow Orin; publishes
/clock and ground-truth /odom after every plant step.""")


def make_node():

    from wow_orin_bringup.demo import find_bundle
    from wow_orin_description import load_robot
    from wow_orin_hil.plant import Plant
    from wow_orin_hil.plant_table import load_table
    from wow_orin_hil.session import HilNode, host_bus_config
    from wow_orin_hw.calibration import default_power_on_pose
    from wow_orin_policy.bundle import load_bundle

    node = HilNode(None)  # no profile: /cmd_vel zero until a user drives it
    v = PARAMETERS.declare_all(node)
    PARAMETERS.attach(node)
    bundle, table, out, link, seed = (v[k] for k in ("bundle", "plant_table", "bus_config_out", "imu_link", "seed"))
    spec = load_robot()
    try:
        b = load_bundle(find_bundle(bundle or None))
        t = load_table(table or None, spec).with_turns(np.random.default_rng(seed))
    except Exception as e:  # noqa: BLE001 - one line, exit 2
        raise ParameterError(str(e)) from None
    plant = Plant(spec, t, (b.thigh, b.shin), default_power_on_pose(spec), seed=seed)
    plant.on_step.append(node.on_plant_step)
    host_bus_config(plant, None, Path(out))
    plant.start()
    p = Path(link)
    p.unlink(missing_ok=True)
    p.symlink_to(plant.imu.path)
    node.plant = plant
    return node


def work(node, stop: threading.Event) -> None:
    while not stop.wait(0.02):
        if node.plant.held and node.hw_mode == "active":
            node.plant.release()


def main(argv: list[str] | None = None) -> int:
    return run_node("hil_plant", make_node, argv, usage=USAGE, work=work,
                    before_destroy=lambda node: node.plant.stop())


if __name__ == "__main__":
    sys.exit(main())
