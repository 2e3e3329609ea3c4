"""The paper's experiments on the stack's cores: the reproduction of the ICRA 2017 figures, its
report and the comparison classifiers (no ROS)."""

__version__ = '0.1.0'
