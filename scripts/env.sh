# Source me: the project's shell (venv + colcon install space + local-only DDS).
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$_root/.venv/bin/activate"
# colcon's setup scripts read unset variables: relax `set -u` (if the caller set it) meanwhile.
case $- in *u*) _nounset=1; set +u ;; *) _nounset=0 ;; esac
# shellcheck disable=SC1091
source "$_root/install/setup.bash"
[ "$_nounset" = 1 ] && set -u
unset _nounset
export PATH="$_root/install/bin:$PATH"
# Keep DDS discovery on this machine unless the user chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
unset _root
