"""Where the checkout's packages are: the repository root, ``src/`` and every package in it."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / 'src'
#: every ament_python package of the stack (a directory of src/ with a setup.py)
PACKAGES = tuple(sorted(p.parent.name for p in SRC.glob('*/setup.py')))
#: the params files of the nodes (tactile_bringup installs them to share/tactile_bringup/config/)
CONFIG = SRC / 'tactile_bringup' / 'config'
