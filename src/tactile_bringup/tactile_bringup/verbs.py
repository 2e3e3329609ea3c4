"""The ``tactile`` verbs of tactile_bringup (entry points ``tactile.verbs``):
``('module:function', 'help line')``."""

DEMO = ('tactile_bringup.demo:main',
        'live demo: simulator -> compressor -> classifier, accuracy at the end')
FAKE_DEVICE = ('tactile_bringup.fake_device:main',
               'a fake serial skin (the documented frame format) on a pty, for the driver')
