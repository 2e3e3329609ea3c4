#!/usr/bin/env bash
# Create or refresh .venv: pinned requirements + the packages in editable mode.
# Idempotent: a stamp of the inputs skips pip when nothing changed. Prints the venv's python.
# TACTILE_VENV: the venv (default .venv); TACTILE_REQUIREMENTS: the requirements file (default
# requirements.txt; requirements/floor.txt gives the Ubuntu 24.04 floor, scripts/test.sh --floor).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${TACTILE_VENV:-$root/.venv}"
reqs="${TACTILE_REQUIREMENTS:-$root/requirements.txt}"

pick_python() {
  for cand in "${PYTHON:-}" python3.11 python3.12 python3; do
    [ -n "$cand" ] || continue
    command -v "$cand" >/dev/null 2>&1 || continue
    if "$cand" -c 'import sys; sys.exit(0 if sys.version_info[:2] in ((3, 11), (3, 12)) else 1)'; then
      echo "$cand"; return 0
    fi
  done
  echo "bootstrap: need Python 3.11 or 3.12 (the ROS 2 Jazzy wheels exist only for those)" >&2
  return 1
}

if [ ! -x "$venv/bin/python" ]; then
  py="$(pick_python)"
  if ! "$py" -m venv "$venv" 2>/dev/null; then
    echo "bootstrap: '$py -m venv' failed; on Debian/Ubuntu: apt-get install python3-venv" >&2
    exit 1
  fi
fi

stamp="$venv/.tactile-stamp"
# (the file's name too: the same venv switched to another requirements file is reinstalled)
want="$( { echo "$reqs"; cat "$reqs" "$root"/requirements/*.txt "$root"/src/*/setup.py \
           "$root"/src/*/setup.cfg; } | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "bootstrap: installing pinned requirements into $venv (about 1 minute on first run)" >&2
  # (grep drops pip's warnings about this machine's absent local mirror folders)
  quiet_pip() { "$venv/bin/python" -m pip --disable-pip-version-check "$@" 2>&1 | { grep -v "' is ignored: it is neither a file nor a directory" || true; } >&2; }
  quiet_pip install --quiet -r "$reqs"
  # every package under src/ (each an ament_python package with its setup.py)
  packages=$(cd "$root/src" && ls -d */setup.py | cut -d/ -f1)
  for pkg in $packages; do
    rm -rf "${venv:?}/lib/$pkg"  # its console scripts only: renamed or removed ones must not linger
    quiet_pip install --quiet --no-deps --no-build-isolation -e "$root/src/$pkg"
  done
  # setup.cfg sends console scripts to <prefix>/lib/<pkg>/ (where `ros2 run` looks); link them
  # into the venv's bin/ too so each node and command runs by name.
  # (links left by renamed or removed console scripts dangle: drop them first)
  find "$venv/bin" -maxdepth 1 -xtype l -delete
  for pkg in $packages; do
    for exe in "$venv/lib/$pkg"/*; do
      [ -f "$exe" ] && [ -x "$exe" ] && ln -sf "$exe" "$venv/bin/$(basename "$exe")"
    done
  done
  echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
