#!/usr/bin/env bash
# Debian's chromium for the headless-browser test of `tactile view --web` (playwright drives it
# with executable_path; playwright's own browser download cannot work offline). Idempotent: a
# present chromium returns at once. Needs root for apt-get; without root it only says so.
set -euo pipefail
if command -v chromium >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  echo "install_browser: chromium missing and not root; the browser test will be skipped" >&2
  exit 0
fi
echo "install_browser: apt-get install chromium (about 20 s)" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >/dev/null
apt-get install -y -qq --no-install-recommends chromium >/dev/null
