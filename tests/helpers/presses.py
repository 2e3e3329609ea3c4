"""The short press the ROS-tier press-in-time tests play: three objects at 500 Hz, 25 frames a
press, as simulator parameters and as the same :class:`PressProfile`."""

from __future__ import annotations

OBJECTS = ['racquetball', 'cracker_box', 'mustard_up']
RATE = 500.0
# 6 ms approach, 20 ms press to 10 mm, 20 ms hold, 4 ms release: 25 frames at 500 Hz
PRESS = dict(press_approach_s=0.006, press_duration_s=0.02, press_hold_s=0.02,
             press_release_s=0.004)
DEPTH_M = 0.010


def press_profile():
    """``PRESS`` as the simulator core's PressProfile (10 mm deep)."""
    from tactile_sim.core.press import PressProfile
    return PressProfile(depth=DEPTH_M, press_s=PRESS['press_duration_s'],
                        hold_s=PRESS['press_hold_s'], release_s=PRESS['press_release_s'],
                        approach_s=PRESS['press_approach_s'])
