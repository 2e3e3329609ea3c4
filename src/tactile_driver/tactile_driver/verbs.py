"""The ``tactile`` verbs of tactile_driver (entry points ``tactile.verbs``):
``('module:function', 'help line')``."""

TARE = ('tactile_driver.tools.tare:main', "zero a skin driver's taxels (its ~/tare service)")
