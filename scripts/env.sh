# Source me (bash): . scripts/env.sh
# Sets the workspace up if it never was, activates .venv/ (unless ROS 2 Jazzy is already
# sourced) and sources colcon's install/setup.bash. Leaves shell options alone. Discovery is
# the nodes' --hosts local|subnet (graph/run_options.py), not set here.
_nash_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_nash_root/install/setup.bash" ] ||
   { [ "${ROS_DISTRO:-}" != jazzy ] && [ ! -f "$_nash_root/.venv/.nash_cl_stamp" ]; }; then
  bash "$_nash_root/scripts/setup.sh" || { echo "env.sh: setup failed" >&2; unset _nash_root; return 1; }
fi
if [ "${ROS_DISTRO:-}" != jazzy ]; then
  . "$_nash_root/.venv/bin/activate"
  unset _ROS_WHEELS_BOOTSTRAP_COMPLETE  # let the venv's python set its own LD_LIBRARY_PATH
  case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;;
    *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
  case ":${CMAKE_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;;
    *) export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
fi
. "$_nash_root/install/setup.bash"
export LD_LIBRARY_PATH="${LD_LIBRARY_PATH%:}"  # colcon leaves a trailing ":" (= the cwd)
unset _nash_root
