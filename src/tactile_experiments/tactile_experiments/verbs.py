"""The ``tactile`` verbs of tactile_experiments (entry points ``tactile.verbs``):
``('module:function', 'help line')``."""

REPRODUCE = ('tactile_experiments.cli.reproduce:main',
             "the paper's figures, results.json and a Markdown table")
