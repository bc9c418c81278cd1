"""Real robot logs in: CARMEN text logs and ROS 1 / ROS 2 bags as one :class:`LaserLog`.

``read_log(path)`` picks the reader from the file: ``.bag`` (ROS 1), a ROS 2 bag directory or
``.db3`` / ``.mcap`` file (both through the optional ``rosbags`` library, extra ``logs``),
anything else as a CARMEN log (gzipped or plain). This package knows no memory, simulator or
policy: it turns files into arrays (time stamps, ranges, beam angles, poses) and back.
"""

from dmarm_gym.logs.base import LaserLog, LogError, NaNRangeError
from dmarm_gym.logs.carmen import read_carmen, write_carmen
from dmarm_gym.logs.read import read_log

__all__ = ["LaserLog", "LogError", "NaNRangeError", "read_carmen", "read_log", "write_carmen"]
