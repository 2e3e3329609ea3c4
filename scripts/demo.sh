#!/usr/bin/env bash
# Set up .venv (if needed) and run the main job. Extra arguments go to the demo.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$root/scripts/ros_env.sh"
py="$("$root/scripts/bootstrap.sh")"
cd "$root"
exec "$(dirname "$py")/tactile" demo "$@"
