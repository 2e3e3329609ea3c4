"""The packaged graph files (``tactile run demo``, ``tactile run two_skins``), found by name
through the ``tactile.graphs`` entry point of tactile_bringup."""
