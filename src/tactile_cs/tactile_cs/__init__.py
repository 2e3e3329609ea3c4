"""Scrambled Block Hadamard Ensemble measurements as tactile skin hardware would take them, and
wavelet-sparse recovery of the full image."""

__version__ = '0.1.0'
