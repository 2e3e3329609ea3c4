"""The ``tactile`` verbs of tactile_sim (entry points ``tactile.verbs``):
``('module:function', 'help line')``."""

GENERATE = ('tactile_sim.cli.generate:main',
            "simulate the paper's dataset (16 objects x 360 poses x 7 arrays) into a rosbag2 bag")
