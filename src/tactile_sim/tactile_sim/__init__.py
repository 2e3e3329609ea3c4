"""BubbleTouch-style quasi-static tactile array simulator, the ICRA 2017 datasets as rosbag2, and
the raw taxel image publisher."""

__version__ = '0.1.0'
