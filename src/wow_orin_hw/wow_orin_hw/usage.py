"""The nodes' usage texts: read by the entry points (`--help` before any heavy import) and by
the nodes, so they live in neither."""

from wow_orin_hw.imu_params import IMU_PARAMETERS
from wow_orin_hw.params import PARAMETERS

USAGE = PARAMETERS.usage("""usage: hw_node [--ros-args -p name:=value ...]

The Wow Orin hardware node: Unitree A1 motors over RS-485 or CAN (-p bus_config:=FILE,
default: the bus map shipped with wow_orin_hw). Publishes /joint_states, hardware_mode and
/diagnostics, subscribes /joint_commands; services ~/idle, ~/damping, ~/activate,
~/emergency_stop, ~/reset, ~/calibrate. A parameter out of its bounds, or one the node does
not declare: one line, exit code 2, no port opened. Every exit damps every reachable motor,
then idles it.""")


IMU_USAGE = IMU_PARAMETERS.usage("""usage: imu_node [--ros-args -p name:=value ...]

The Wow Orin body IMU: a VectorNav VN-100 on a serial port (-p port:=/dev/ttyUSB3, -p baud:=921600).
Publishes imu/data (sensor_msgs/Imu, frame imu_link, the conventions of sim_node) and
/diagnostics (stale or garbled stream, lost port). -p configure:=true writes the binary output
register at start; -p mounting_rpy:=[r,p,y] is the device's orientation in imu_link. A bad
parameter, one the node does not declare, or a port that cannot be opened: one line, exit
code 2.""")
