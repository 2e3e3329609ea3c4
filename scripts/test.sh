#!/usr/bin/env bash
# Set up .venv (if needed) and run the whole test suite. Extra arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$root/scripts/ros_env.sh"
py="$("$root/scripts/bootstrap.sh")"
cd "$root"
# Debian chromium for the headless-browser test of the web viewer (quick no-op when present)
bash "$root/scripts/install_browser.sh"
exec "$py" -m pytest tests "$@"
