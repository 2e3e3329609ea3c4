"""The user tools of the tactile skin stack: the ``tactile`` command and its verbs run, record,
replay, inspect and view; the graph-file runner. They know the stack's packages only through
their entry points (:mod:`tactile_tools.plugins`)."""

__version__ = '0.1.0'
