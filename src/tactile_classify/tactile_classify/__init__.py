"""Soft-margin linear DAGSVM on compressed tactile signals, the classifier node, the live demo and
the paper reproduction runner."""

__version__ = '0.1.0'
