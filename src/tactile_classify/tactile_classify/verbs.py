"""The ``tactile`` verbs of tactile_classify (entry points ``tactile.verbs``):
``('module:function', 'help line')``."""

TRAIN = ('tactile_classify.cli.train:main',
         'train a DAGSVM on a dataset or recorded bag for the classifier node')
