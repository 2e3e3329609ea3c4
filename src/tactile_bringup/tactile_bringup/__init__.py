"""Bring-up of the tactile skin graph: graph files, params files, the live demo and a fake serial
skin. It sits above every other package and may use any of them."""

__version__ = '0.1.0'
