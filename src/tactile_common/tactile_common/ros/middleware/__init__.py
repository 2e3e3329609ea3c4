"""Every workaround for the middleware as pinned here, one module per middleware.

- :mod:`.fastdds`: Fast DDS 2.14.5 with rmw_fastrtps_cpp 8.4.3 (the Jazzy PyPI wheels);
- :mod:`.rclpy_events`: rclpy 7.1.6's experimental EventsExecutor (the same wheels).

Each workaround is a :class:`Workaround` row in :data:`WORKAROUNDS`: what goes wrong, the
upstream issue it answers, the versions it applies to, and the environment switch that turns it
off (for a build with the fix). docs/reliability.md tells how each was found; the functions
that implement them live beside their row.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Workaround:
    """One middleware workaround: ``problem`` (what goes wrong without it), ``upstream`` (the
    issue or document it answers), ``applies_to`` (versions), ``switch`` (environment variable
    and values, or how to opt out) and ``where`` (the function or class that does it)."""

    name: str
    problem: str
    upstream: str
    applies_to: str
    switch: str
    where: str


def all_workarounds() -> tuple[Workaround, ...]:
    """The workarounds of every middleware module, in module order."""
    from tactile_common.ros.middleware import fastdds, rclpy_events
    return fastdds.WORKAROUNDS + rclpy_events.WORKAROUNDS
