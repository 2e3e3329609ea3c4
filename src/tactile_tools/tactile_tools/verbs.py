"""The ``tactile`` verbs of tactile_tools (entry points ``tactile.verbs``, see
:mod:`tactile_tools.plugins`): ``('module:function', 'help line')``."""

RUN = ('tactile_tools.run_graph:main',
       'start a graph file (nodes, namespaces, parameters, remaps): one process or one per node')
RECORD = ('tactile_tools.record:main', 'record topics into a rosbag2 (MCAP) bag')
REPLAY = ('tactile_tools.replay:main', 'publish a recorded bag at its recorded timing')
INSPECT = ('tactile_tools.inspect_graph:main',
           'look at the live graph: list, node, topic, param, echo, hz, view')
VIEW = ('tactile_tools.viewers.view_cli:main',
        'live viewers: --web (browser page) or --foxglove (Foxglove WebSocket bridge)')
