"""The ``tactile`` verbs of tactile_experiments (entry points ``tactile.verbs``):
``('module:function', 'help line')``."""

REPRODUCE = ('tactile_experiments.cli.reproduce:main',
             "the paper's figures, results.json and a Markdown table")
CHAIN_STUDY = ('tactile_experiments.cli.chain_study:main',
               'accuracy through the skin measurement chain: vs ADC bits and vs noise (figures)')
DESIGN = ('tactile_experiments.cli.design:main',
          'design a skin: sweep m, Phi, bits, noise, channels, rate; accuracy, frame time, '
          'bytes/s, Pareto front')
