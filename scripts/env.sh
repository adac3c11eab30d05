# Source this file to use the built workspace from a shell:
#   source scripts/env.sh
# It puts the virtual environment (rclpy, message packages, colcon) and the
# colcon install space on the path, the way a ROS 2 Jazzy underlay + overlay would.
_cea_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The PyPI wheels install their ament index into the venv prefix.
export AMENT_PREFIX_PATH="$_cea_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PATH="$_cea_root/.venv/bin:$PATH"
# colcon's setup scripts read unset variables: source them with nounset off.
case $- in *u*) _cea_nounset=1; set +u ;; *) _cea_nounset= ;; esac
# shellcheck disable=SC1091
source "$_cea_root/install/setup.bash"
[ -n "$_cea_nounset" ] && set -u
unset _cea_nounset
# The interface packages scripts/build_interfaces.py built (a ROS-like prefix).
if [ -d "$_cea_root/install/interfaces/share" ]; then
  export AMENT_PREFIX_PATH="$_cea_root/install/interfaces:$AMENT_PREFIX_PATH"
  for _cea_site in "$_cea_root"/install/interfaces/lib/python3.*/site-packages; do
    [ -d "$_cea_site" ] && export PYTHONPATH="$_cea_site${PYTHONPATH:+:$PYTHONPATH}"
  done
  unset _cea_site
fi
# Keep DDS discovery on this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# The stack's Fast DDS profile (participants re-announced every 0.25 s: peers found within a
# fraction of a second), for this shell's own participants (tests, benches) too; a profile
# file of the user's is kept.
_cea_profile="$_cea_root/install/cea_arm_ros/share/cea_arm_ros/config/fastdds_profile.xml"
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}${FASTDDS_DEFAULT_PROFILES_FILE:-}" ] && [ -f "$_cea_profile" ]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_cea_profile"
fi
unset _cea_profile
unset _cea_root

# ros2run PKG EXE [ARGS...]: start an executable exactly as `ros2 run` resolves it
# (package prefix from the ament index, then lib/PKG/EXE). With ROS 2 Jazzy
# installed, `ros2 run PKG EXE` does the same.
ros2run() {
  local pkg="$1" exe="$2"; shift 2
  local prefix
  prefix="$(python -c 'import sys; from ament_index_python.packages import get_package_prefix; print(get_package_prefix(sys.argv[1]))' "$pkg")" || return 1
  "$prefix/lib/$pkg/$exe" "$@"
}
