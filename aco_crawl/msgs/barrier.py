"""The answers that hold a repeatable crossing's simulation: sensor_msgs/TimeReference, built and read here.

A node that the simulator waits for (``lockstep_barriers``, sim.pacer's
barriers) answers the states it must answer with one TimeReference:
``header.stamp`` is the state handled (an /odom stamp), ``time_ref`` the time of
the next state it must answer (the simulator steps freely until then), and
``source`` the node's name. ``FOREVER`` as ``time_ref``: no state needs it again.
"""
from sensor_msgs.msg import TimeReference

from aco_crawl.msgs.conversions import seconds_to_stamp, stamp_seconds

#: A time_ref no state reaches: the node need not be waited for again (2^31 - 1 s, the largest stamp).
FOREVER = float(2**31 - 1)


def barrier_msg(handled: float, until: float, source: str) -> TimeReference:
    """Return the answer to the state at ``handled`` s: wait for me again at the state at ``until`` s."""
    msg = TimeReference()
    msg.header.stamp = seconds_to_stamp(handled)
    msg.time_ref = seconds_to_stamp(min(until, FOREVER))
    msg.source = source
    return msg


def barrier_times(msg: TimeReference):
    """Return (handled, until) in seconds of an answer."""
    return stamp_seconds(msg.header.stamp), stamp_seconds(msg.time_ref)
