#!/usr/bin/env bash
# The two entry points of the README:  ./run.sh demo   (set up, run the main job: the ROS 2 pursuit demo)
#                                       ./run.sh test   (set up, run lint, types and the tests)
set -euo pipefail
cd "$(dirname "$0")"
cmd=${1:-}
shift || true
case "$cmd" in
  demo)
    scripts/setup.sh
    # 6 defender nodes with the shipped actor, attacker and simulator over loopback; outcome and plots
    exec .venv/bin/formpursuit-launch --defenders 6 --policy actor --seed 0 --plot out/ros_demo "$@"
    ;;
  test)
    scripts/setup.sh
    .venv/bin/ruff check src tests bench sim_bridge
    .venv/bin/mypy
    exec .venv/bin/python -m pytest "$@"
    ;;
  *)
    echo "usage: ./run.sh demo|test [args...]" >&2
    exit 2
    ;;
esac
