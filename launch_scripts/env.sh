# Source me: environment shared by every cdmp script (venv, interface package, Rust binary).
# Usage: source launch_scripts/env.sh
CDMP_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export CDMP_ROOT
export CDMP_VENV="${CDMP_VENV:-$CDMP_ROOT/.venv}"
export CDMP_BUILD="${CDMP_BUILD:-$CDMP_ROOT/build}"
export CDMP_BIN="$CDMP_ROOT/target/release/cdmp"
if [ -d "$CDMP_VENV" ]; then
  export PATH="$CDMP_VENV/bin:$PATH"
  export AMENT_PREFIX_PATH="$CDMP_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$CDMP_VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
fi
# the built cdmp_msgs interface package (see launch_scripts/setup.sh)
if [ -d "$CDMP_BUILD/msgs_install" ]; then
  for d in "$CDMP_BUILD"/msgs_install/*/; do
    [ -d "$d/lib" ] && export LD_LIBRARY_PATH="$d/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    [ -d "$d" ] && export AMENT_PREFIX_PATH="${d%/}:$AMENT_PREFIX_PATH"
    for p in "$d"lib/python3*/site-packages; do
      [ -d "$p" ] && export PYTHONPATH="$p${PYTHONPATH:+:$PYTHONPATH}"
    done
  done
fi
export PYTHONPATH="$CDMP_ROOT/sim_bridge${PYTHONPATH:+:$PYTHONPATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Fast DDS (rclpy side): 4 MB socket buffers so that 1 kHz trajectories (~400 KB) are not dropped
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$CDMP_ROOT/launch_scripts/fastdds_profile.xml}"
