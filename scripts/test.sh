#!/usr/bin/env bash
# Set up .venv (if needed) and run the whole test suite. Extra arguments go to pytest.
# --floor (first): the same in .venv-floor, built from requirements/floor.txt (Ubuntu 24.04's
# versions), running only the tiers that need no node processes, browser or colcon build.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$root/scripts/ros_env.sh"
# cache compiled bytecode (in the gitignored __pycache__/ folders): with PYTHONDONTWRITEBYTECODE
# set, every test worker and node process compiled the project's modules, and pytest rewrote
# every test module, on every run (the pure tier took 60 s here, 46-51 s with the cache)
unset PYTHONDONTWRITEBYTECODE
if [ "${1:-}" = "--floor" ]; then
  shift
  py="$(TACTILE_VENV="${TACTILE_FLOOR_VENV:-$root/.venv-floor}" \
        TACTILE_REQUIREMENTS="$root/requirements/floor.txt" "$root/scripts/bootstrap.sh")"
  cd "$root"
  exec "$py" -m pytest tests -m "not (processes or browser or colcon)" "$@"
fi
py="$("$root/scripts/bootstrap.sh")"
cd "$root"
# --fast (first): only the pure tier (no ROS, no processes), under a minute; docs/testing.md
if [ "${1:-}" = "--fast" ]; then
  shift
  # two workers: the pure tier is CPU-bound, one per core (61 s on one, 41 s on two, here)
  exec "$py" -m pytest -n 2 -m "pure and not slow" "$@"
fi
# Debian chromium for the headless-browser test of the web viewer (quick no-op when present)
bash "$root/scripts/install_browser.sh"
# three workers on two cores: a third of the suite's time is spent waiting (discovery, node
# start-up, stops), so a third worker keeps both cores busy (docs/testing.md)
exec "$py" -m pytest -n 3 "$@"
