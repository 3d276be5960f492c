"""When the crawling iCub has fallen: one rule for the simulator, the crawl metrics and the benchmarks.

The robot is on hands and knees while its trunk stays low-rolled, off the
floor and not nose-down. No ROS and no PyBullet here.
"""

#: A trunk roll beyond this (rad) has rolled the robot over.
FALL_ROLL = 1.0
#: A trunk (base_link origin) lower than this (m) has collapsed onto the floor.
FALL_HEIGHT = 0.16
#: A head-down pitch beyond this (rad; pitch > 0 is head-down) has pitched it onto its face.
FALL_PITCH_DOWN = 0.6


def has_fallen(roll: float, pitch: float, height: float) -> bool:
    """Tell whether a trunk at this roll, pitch (rad) and height (m) is no longer on hands and knees."""
    return bool(abs(roll) > FALL_ROLL or height < FALL_HEIGHT or pitch > FALL_PITCH_DOWN)
