#!/usr/bin/env bash
# Check that the colcon workspace ros2_ws builds: colcon build of its ament_python packages into a temporary
# directory (build, install and log bases there; nothing is written into the repository). Fails on any
# error. Needs colcon-common-extensions and ros-jazzy-ament-package (pinned in requirements-ros.txt) in
# .venv, or a sourced ROS 2 Jazzy installation with colcon on PATH.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
if [ -x .venv/bin/colcon ]; then
  colcon=.venv/bin/colcon
  export PATH="$repo/.venv/bin:$PATH"  # colcon runs setup.py with the venv's python
else
  colcon=$(command -v colcon) || { echo "colcon_check: colcon not found" >&2; exit 1; }
fi
py=python3
[ -x .venv/bin/python ] && py="$repo/.venv/bin/python"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/formpursuit_colcon.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
export COLCON_HOME="$tmp/colcon_home"  # no user-wide colcon defaults or mixins
export COLCON_LOG_PATH="$tmp/log"
"$colcon" build --base-paths ros2_ws/src --build-base "$tmp/build" --install-base "$tmp/install" \
  --event-handlers console_direct- summary+
for pkg in formpursuit_msgs_py formpursuit_nodes sim_bridge formpursuit_bringup; do
  test -f "$tmp/install/$pkg/share/$pkg/package.xml" || { echo "colcon_check: $pkg not installed" >&2; exit 1; }
  test -f "$tmp/install/$pkg/share/ament_index/resource_index/packages/$pkg" \
    || { echo "colcon_check: $pkg has no ament index marker" >&2; exit 1; }
done
test -f "$tmp/install/formpursuit_nodes/share/formpursuit_nodes/ros/fastdds_loopback.xml"
for exe in defender team referee attacker commander recorder safety estop launch replay plot_run view; do
  test -x "$tmp/install/formpursuit_nodes/lib/formpursuit_nodes/$exe" \
    || { echo "colcon_check: executable $exe missing" >&2; exit 1; }
done
test -x "$tmp/install/sim_bridge/lib/sim_bridge/sim"
share="$tmp/install/formpursuit_bringup/share/formpursuit_bringup"
for f in launch/sim_team.launch.py launch/real_team.launch.py launch/robot.launch.py config/paper.yaml \
    config/lab.yaml config/ros_lab.yaml config/scenarios/paper.yaml config/rosters/lab_real.yaml; do
  test -f "$share/$f" || { echo "colcon_check: formpursuit_bringup does not install $f" >&2; exit 1; }
done
# The installed configuration is found from the install prefix alone (a robot without the source tree).
"$py" -c '
import sys
from formpursuit.settings.config import installed_config_dir
found = installed_config_dir([sys.argv[1]])
assert found is not None and (found / "scenarios" / "arena.yaml").is_file(), found
from formpursuit.settings.roster import load_roster
roster = load_roster(found / "rosters" / "lab_real.yaml")  # its configuration, relative to it, installed too
assert roster.config is not None and roster.config.startswith(str(found)), roster.config
print("installed config:", found)
' "$tmp/install/formpursuit_bringup"
# The installed copies import from the install prefix (not from the source tree) and find the profile there.
site=$(find "$tmp/install/formpursuit_nodes/lib" -maxdepth 2 -type d -name site-packages | head -n 1)
(cd "$tmp" && AMENT_PREFIX_PATH="$tmp/install/formpursuit_nodes" PYTHONPATH="$site" \
  "$py" -c '
import sys
import formpursuit_nodes.launch.processes as pr
assert pr.__file__.startswith(sys.argv[1]), pr.__file__
print("installed profile:", pr.find_loopback_profile())
' "$tmp/install")
echo "colcon_check: OK (4 packages)"
