"""aco_crawl.bag without ROS processes: serialized rclpy messages in, the same messages out of a real MCAP bag."""
import shutil

import pytest
import yaml
from geometry_msgs.msg import Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.serialization import deserialize_message, serialize_message

from aco_crawl.bag import BackgroundBagWriter, BagError, BagWriter, bag_info, read_bag, receive_times, repair

TYPES = {'/odom': (Odometry, 'nav_msgs/msg/Odometry'), '/cmd_vel': (Twist, 'geometry_msgs/msg/Twist'),
         '/map': (OccupancyGrid, 'nav_msgs/msg/OccupancyGrid')}
LATCHED = [{'history': 'keep_last', 'depth': 1, 'reliability': 'reliable', 'durability': 'transient_local'}]


def messages():
    """(topic, timestamp_ns, message): 20 odometry and 10 twist messages, one map, in time order."""
    out = []
    grid = OccupancyGrid()
    grid.header.frame_id = 'map'
    grid.info.width, grid.info.height, grid.info.resolution = 4, 2, 0.25
    grid.data = [0, 100, -1, 0, 0, 0, 100, 100]
    out.append(('/map', 1_000, grid))
    for i in range(20):
        odom = Odometry()
        odom.header.stamp.sec, odom.header.frame_id, odom.child_frame_id = i, 'map', 'base_link'
        odom.pose.pose.position.x, odom.twist.twist.angular.z = 0.01 * i, -0.5
        out.append(('/odom', 2_000 + 100 * i, odom))
        if i % 2 == 0:
            twist = Twist()
            twist.linear.x, twist.angular.z = 0.1, 0.02 * i
            out.append(('/cmd_vel', 2_050 + 100 * i, twist))
    return out


def write_bag(path, flush_period_s=1.0):
    writer = BagWriter(path, flush_period_s)
    for topic, (_, msgtype) in TYPES.items():
        writer.add_topic(topic, msgtype, LATCHED if topic == '/map' else None)
    for topic, stamp, msg in messages():
        writer.write(topic, stamp, serialize_message(msg), stamp + 7)
    return writer


def test_a_bag_gives_back_the_messages_written_in_time_order(tmp_path):
    write_bag(tmp_path / 'bag').close()
    back = list(read_bag(tmp_path / 'bag', raw=True))
    expected = messages()
    assert [(m.topic, m.msgtype, m.timestamp_ns) for m in back] == \
        [(topic, TYPES[topic][1], stamp) for topic, stamp, _ in expected]
    for m, (_, _, msg) in zip(back, expected):
        assert deserialize_message(m.message, TYPES[m.topic][0]) == msg


def test_read_bag_deserializes_with_the_jazzy_definitions_and_filters_topics(tmp_path):
    write_bag(tmp_path / 'bag').close()
    odom = list(read_bag(tmp_path / 'bag', ['odom']))
    assert {m.topic for m in odom} == {'/odom'} and len(odom) == 20
    assert odom[5].message.pose.pose.position.x == pytest.approx(0.05)
    assert odom[5].message.child_frame_id == 'base_link' and odom[5].message.header.stamp.sec == 5
    (grid,) = read_bag(tmp_path / 'bag', ['/map'])
    assert list(grid.message.data) == [0, 100, -1, 0, 0, 0, 100, 100]
    assert list(read_bag(tmp_path / 'bag', ['/nothing'])) == []


def test_a_joint_state_of_positions_only_reads_back_from_a_bag(tmp_path):
    # rclpy's bytes of empty velocity and effort sequences end 8 bytes past the message (rosbags 0.11 refused them)
    from sensor_msgs.msg import JointState
    from aco_crawl.bag import deserialize
    msgs = [JointState(name=['a', 'bb', 'ccc'][:n], position=[0.5, -1.0, 2.0][:n]) for n in (1, 2, 3)]
    writer = BagWriter(tmp_path / 'bag', 1.0)
    writer.add_topic('/joint_commands', 'sensor_msgs/msg/JointState')
    for k, msg in enumerate(msgs):
        msg.header.stamp.sec = k
        writer.write('/joint_commands', 1_000 + k, serialize_message(msg), 1_000 + k)
    writer.close()
    back = list(read_bag(tmp_path / 'bag', ['/joint_commands']))
    assert [list(m.message.name) for m in back] == [list(m.name) for m in msgs]
    assert [list(m.message.position) for m in back] == [list(m.position) for m in msgs]
    assert [len(m.message.velocity) + len(m.message.effort) for m in back] == [0, 0, 0]
    from rosbags.serde import SerdeError
    with pytest.raises(SerdeError):                  # a message cut short is still refused
        deserialize(serialize_message(msgs[2])[:-12], 'sensor_msgs/msg/JointState')


def test_bag_info_and_metadata_yaml_say_mcap_the_topics_types_counts_and_duration(tmp_path):
    write_bag(tmp_path / 'bag').close()
    info = bag_info(tmp_path / 'bag')
    assert info['storage'] == 'mcap' and info['message_count'] == 31
    assert {name: (t['type'], t['count']) for name, t in info['topics'].items()} == {
        '/odom': ('nav_msgs/msg/Odometry', 20), '/cmd_vel': ('geometry_msgs/msg/Twist', 10),
        '/map': ('nav_msgs/msg/OccupancyGrid', 1)}
    assert info['start_ns'] == 1_000 and info['duration_s'] == pytest.approx((3_900 - 1_000 + 1) * 1e-9)
    assert info['topics']['/map']['qos'][0]['durability'] == 'transient_local'
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap' and meta['version'] == 9 and meta['message_count'] == 31
    assert meta['relative_file_paths'] == ['bag.mcap']
    assert {t['topic_metadata']['name']: t['topic_metadata']['type'] for t in meta['topics_with_message_count']} \
        == {topic: msgtype for topic, (_, msgtype) in TYPES.items()}
    assert all(t['topic_metadata']['type_description_hash'].startswith('RIHS01_')
               for t in meta['topics_with_message_count'])


def test_the_publish_time_holds_the_second_stamp(tmp_path):
    write_bag(tmp_path / 'bag').close()
    assert receive_times(tmp_path / 'bag', 'cmd_vel') == [(2_050 + 100 * i, 2_057 + 100 * i) for i in range(0, 20, 2)]


def test_an_unclosed_bag_keeps_what_was_flushed_and_repair_makes_it_readable(tmp_path):
    writer = write_bag(tmp_path / 'bag')
    writer.flush()
    writer.write('/cmd_vel', 10_000, serialize_message(Twist()))     # after the flush: lost in a kill
    shutil.copytree(tmp_path / 'bag', tmp_path / 'killed')          # the files as a SIGKILL leaves them
    writer.close()
    with pytest.raises(BagError, match='repair'):
        list(read_bag(tmp_path / 'killed'))
    assert repair(tmp_path / 'killed') == 31
    # Compared as messages: rclpy's CDR leaves its alignment padding unset, so two serializations of
    # one message need not be the same bytes.
    types = {topic: msg_type for topic, (msg_type, _) in TYPES.items()}
    assert [(m.topic, m.timestamp_ns, deserialize_message(m.message, types[m.topic]))
            for m in read_bag(tmp_path / 'killed', raw=True)] == messages()
    assert bag_info(tmp_path / 'killed')['topics']['/map']['qos'][0]['durability'] == 'transient_local'
    assert receive_times(tmp_path / 'killed', '/odom')[0] == (2_000, 2_007)
    assert repair(tmp_path / 'killed') is None                      # a readable bag is left alone


def test_an_existing_directory_and_an_unknown_type_are_refused(tmp_path):
    (tmp_path / 'taken').mkdir()
    with pytest.raises(BagError, match='exists'):
        BagWriter(tmp_path / 'taken')
    with BagWriter(tmp_path / 'bag') as writer, pytest.raises(BagError, match='no Jazzy definition'):
        writer.add_topic('/custom', 'my_msgs/msg/Thing')


def test_the_background_writer_writes_everything_queued_before_close(tmp_path):
    writer = BackgroundBagWriter(tmp_path / 'bag', flush_period_s=0.05)
    writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist')
    for i in range(500):
        writer.write('/cmd_vel', i, serialize_message(Twist()))
    assert writer.close(10.0) and writer.error is None
    assert writer.counts == {'/cmd_vel': 500} and bag_info(tmp_path / 'bag')['message_count'] == 500
