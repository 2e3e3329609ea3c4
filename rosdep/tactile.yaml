# rosdep keys the tactile packages need that ros/rosdistro does not define (checked against its
# rosdep/base.yaml and rosdep/python.yaml at commit 8468e88 of 2026-08-22). Register this file once
# before `rosdep install` (docs/ros2_install.md); each key is a candidate for upstream.
#
# numba: the upstream key python3-numba names the apt package, which Ubuntu 24.04 (noble) does not
# have (packages.ubuntu.com lists python3-numba for jammy, then questing on): pip.
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
# PyWavelets and threadpoolctl: apt packages on noble (python3-pywt 1.1.1, python3-threadpoolctl
# 3.1.0) and Debian, without an upstream key.
python3-pywt:
  debian: [python3-pywt]
  ubuntu: [python3-pywt]
python3-threadpoolctl:
  debian: [python3-threadpoolctl]
  ubuntu: [python3-threadpoolctl]
# mcap (the reader under `tactile record`) and foxglove-sdk (`tactile view --foxglove`): on PyPI
# only. Upstream has mcap-ros2-support, which pulls mcap in, but no key for mcap itself.
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
# pydantic 2 (the file schemas): upstream python3-pydantic is noble's apt package, pydantic
# 1.10.14; there is no upstream pip key.
python3-pydantic-pip:
  debian:
    pip:
      packages: [pydantic]
  ubuntu:
    pip:
      packages: [pydantic]
# dask.distributed (tactile chain-study / tactile design on a LocalCluster or a running cluster):
# pip, at the dev venv's tested version (noble's python3-distributed was not checked).
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed]
  ubuntu:
    pip:
      packages: [distributed]
