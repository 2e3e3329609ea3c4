"""Live viewers of the tactile graph: a Foxglove WebSocket bridge and a browser page.

``core`` is pure (colour map, label scoring, latency statistics, decimation, CDR stamp parsing)
and tested without ROS; ``source`` is the one ROS node both viewers read; ``foxglove_bridge`` and
``web`` turn its snapshots into Foxglove channels and a web page; ``view_cli`` is ``tactile view``.
"""
