#!/usr/bin/env bash
# The two entry points of the README:  ./run.sh demo   (set up, run the main job: the ROS 2 pursuit demo)
#                                       ./run.sh test   (set up, run lint, types and the fast tier of tests)
# ./run.sh test --all runs every test (the fast tier and the tests marked slow), ./run.sh test --slow only
# the slow ones; any other argument goes to pytest. CI (.ci/run) runs the fast tier, the slow one, then the
# fast tier again with numpy's SIMD dispatch held below AVX2 (docs/testing.md).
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
    tier=(-m "not slow")
    case "${1:-}" in
      --all) tier=(); shift ;;
      --slow) tier=(-m slow); shift ;;
    esac
    scripts/setup.sh
    .venv/bin/ruff check src tests bench sim_bridge
    .venv/bin/mypy
    # two workers (the machines here have 2 cores); the ROS 2 tests run one at a time on one of them
    # (tests/conftest.py); the 10 slowest tests are listed at the end
    exec .venv/bin/python -m pytest -n 2 --dist loadgroup --durations=10 ${tier[@]+"${tier[@]}"} "$@"
    ;;
  *)
    echo "usage: ./run.sh demo|test [--all|--slow] [pytest args...]" >&2
    exit 2
    ;;
esac
