"""topics: relative names (a namespace or remap moves them), one QoS profile per topic, no bare depth."""
import re
from pathlib import Path

from aco_crawl import topics
from aco_crawl.locomotion.icub import LIMB_LOAD

PACKAGE = Path(topics.__file__).parent


def test_every_name_but_the_clock_is_relative():
    names = [value for key, value in vars(topics).items() if key.isupper() and isinstance(value, str)]
    assert names and all(not name.startswith('/') for name in names if name != topics.CLOCK)
    assert topics.CLOCK == '/clock'                    # where use_sim_time listens


def test_every_topic_has_a_qos_profile():
    for limb in LIMB_LOAD:
        assert topics.load_topic(limb) in topics.QOS
    assert topics.QOS[topics.MAP] is topics.LATCHED_QOS
    assert topics.QOS[topics.ODOM] is topics.STREAM_QOS


def test_no_node_names_a_topic_or_a_qos_depth_itself():
    for path in (PACKAGE / 'nodes').glob('*.py'):
        text = path.read_text()
        assert not re.search(r"create_(publisher|subscription|service)\([^)]*'/", text), path.name
        assert not re.search(r'create_(publisher|subscription)\([^)]*,\s*\d+\s*\)', text), path.name


def test_a_burst_of_contacts_on_collisions_is_queued_not_dropped():
    # 43 contacts started in one state once (issue 16 #9): a KEEP_LAST 10 writer would drop the oldest.
    assert topics.QOS[topics.COLLISIONS] is topics.QUEUED_QOS
