"""foxglove_server as a real process, checked by a Foxglove client nobody here wrote (npm's @foxglove packages).

test/foxglove_client holds the client (client.mjs on @foxglove/ws-protocol, @foxglove/rosmsg and
@foxglove/rosmsg2-serialization, pinned in its package-lock.json); `make test` installs it with `npm ci`.
The test's own client node publishes a latched /map before the client connects and /joint_states,
/odom and /tf (tf2_msgs/TFMessage, as scene_publisher's links tf) while it runs, as a simulation would.
"""
import base64
import json
import os
import socket
import subprocess
import time
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid, Odometry
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from aco_crawl import scene
from aco_crawl.analysis.rerun_view import free_port
from aco_crawl.environment import ros_env
from aco_crawl.msgs.conversions import grid_to_msg
from aco_crawl.orchestrate import RosClient
from aco_crawl.planning.grid import parse_text_map
from aco_crawl.process import NodeProcess
from aco_crawl.topics import JOINT_STATES, MAP, ODOM, TF
from test_view import listeners

pytestmark = pytest.mark.timeout(180)
CLIENT = Path(__file__).parent / 'foxglove_client'
BOARD = parse_text_map("""
..#
#..
""")
MESH = next(v.mesh for v in scene.robot_model().visuals if v.mesh)
OUTSIDE = ('package://../etc/passwd', 'package://iCub/../../../../../../etc/passwd', 'file:///etc/passwd')


@pytest.fixture(scope='module')
def server(tmp_path_factory):
    assert (CLIENT / 'node_modules' / '@foxglove' / 'ws-protocol').is_dir(), \
        'the Foxglove client is not installed: run make test (it runs npm ci in test/foxglove_client)'
    port = free_port()
    node = NodeProcess('foxglove_server', {'port': port, 'discovery_period': 0.2}, env=ros_env(),
                       run_dir=tmp_path_factory.mktemp('logs')).start()
    client = RosClient('foxglove_test_client')
    maps = client.publisher(OccupancyGrid, MAP)
    maps.publish(grid_to_msg(BOARD, Time()))
    try:
        assert client.wait_for_subscribers(maps, 30), 'foxglove_server did not subscribe to the latched /map'
        yield node, client, port
    finally:
        client.close()
        code = node.stop()
    assert code == 0, f'foxglove_server did not exit cleanly on SIGINT: {code}'


def run_client(client: RosClient, port: int, assets, timeout: float = 40.0, period: float = 0.05):
    """Run client.mjs while the test publishes /joint_states, /odom and /tf every ``period`` s.

    Return (exit status, its JSON, how many of each were published).
    """
    states, odom = client.publisher(JointState, JOINT_STATES), client.publisher(Odometry, ODOM)
    tf = client.publisher(TFMessage, TF)
    proc = subprocess.Popen(['node', str(CLIENT / 'client.mjs'), f'ws://127.0.0.1:{port}', str(timeout - 5),
                             *assets], cwd=CLIENT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    k, deadline = 0, time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        k += 1
        js = JointState(name=['l_elbow'], position=[0.5])
        js.header.stamp = Time(sec=k)
        states.publish(js)
        msg = Odometry(child_frame_id='base_link')
        msg.header.frame_id, msg.header.stamp = 'map', Time(sec=k)
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.orientation.w = 1.25, 0.5, 1.0
        odom.publish(msg)
        link = TransformStamped(child_frame_id='base_link')
        link.header.frame_id, link.header.stamp = 'map', Time(sec=k)
        link.transform.translation.x = 1.25
        tf.publish(TFMessage(transforms=[link]))
        client.spin_once(period)
    try:
        out, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    lines = out.strip().splitlines()
    return proc.returncode, (json.loads(lines[-1]) if lines else {'stderr': err[-2000:]}), k


def test_a_foxglove_client_lists_subscribes_decodes_odom_and_map_and_fetches_a_mesh(server):
    node, client, port = server
    code, got, _ = run_client(client, port, [MESH, *OUTSIDE])
    assert code == 0, got
    assert 'assets' in got['capabilities'] and got['server'] == 'aco_crawl'
    for topic, schema in (('/odom', 'nav_msgs/msg/Odometry'), ('/map', 'nav_msgs/msg/OccupancyGrid'),
                          ('/joint_states', 'sensor_msgs/msg/JointState'), ('/tf', 'tf2_msgs/msg/TFMessage')):
        assert got['channels'][topic] == {'encoding': 'cdr', 'schemaName': schema, 'schemaEncoding': 'ros2msg'}
    assert got['decoded']['/odom'] == {'frame_id': 'map', 'child_frame_id': 'base_link', 'x': 1.25, 'y': 0.5}
    assert got['decoded']['/tf'] == [{'parent': 'map', 'child': 'base_link', 'x': 1.25, 'w': 1.0}]
    board = got['decoded']['/map']          # latched before the client came: sent again on its subscribe
    assert (board['width'], board['height'], board['resolution']) == (3, 2, 1.0)
    assert board['data'] == grid_to_msg(BOARD, Time()).data.tolist()
    assert got['assets'][MESH] == {'status': 'ok', 'bytes': scene.resolve_package_uri(MESH).stat().st_size}
    for uri in OUTSIDE:
        assert got['assets'][uri]['status'] == 'error', uri


def test_a_stream_goes_out_at_most_stream_rate_hz_times_a_second_and_a_latched_topic_once(server):
    node, client, port = server
    seconds = 4.0
    # /joint_states and /odom published about 200 times a second: the server sends each at most 20 a second
    code, got, published = run_client(client, port, ['--watch', '/joint_states,/odom,/map'], timeout=seconds + 5,
                                      period=0.005)
    assert code == 0, got
    assert published > 300, published
    for topic in ('/joint_states', '/odom'):
        assert 10 <= got['counts'][topic] <= 20 * seconds + 5, (topic, got['counts'], published)
    assert got['counts']['/map'] == 1                # latched: sent once, on the subscribe


def ws_handshake(port: int, protocol: str) -> socket.socket:
    """Open a TCP connection and send a WebSocket upgrade asking for ``protocol``; return the socket."""
    sock = socket.create_connection(('127.0.0.1', port), timeout=5)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f'GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n'
                  f'Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n'
                  f'Sec-WebSocket-Protocol: {protocol}\r\n\r\n').encode())
    return sock


def text_frame(payload: bytes, declared: int = None) -> bytes:
    """Return a masked client text frame of ``payload`` (its header may declare another length)."""
    length = len(payload) if declared is None else declared
    size = bytes([0x80 | length]) if length < 126 else bytes([0x80 | 126]) + length.to_bytes(2, 'big')
    header = bytes([0x81]) + size
    mask = os.urandom(4)
    return header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def test_bad_clients_never_break_the_server(server):
    node, client, port = server
    wrong = ws_handshake(port, 'not.a.protocol')           # a wrong subprotocol
    wrong.recv(1024)
    wrong.close()
    for payload in (b'{"op": "subscribe", "subscriptions": "none"}', b'not json at all {{{',
                    b'{"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 999999}]}',
                    b'{"op": "fetchAsset", "uri": "package://../etc/passwd", "requestId": 7}'):
        sock = ws_handshake(port, 'foxglove.sdk.v1')
        sock.recv(4096)
        sock.sendall(text_frame(payload))
        time.sleep(0.2)
        sock.close()
    cut = ws_handshake(port, 'foxglove.sdk.v1')           # disconnects in the middle of a message
    cut.recv(4096)
    cut.sendall(text_frame(b'{"op": "subscribe", "subscr', declared=300)[:20])
    cut.close()
    for _ in range(20):                                   # and a client that connects and vanishes at once
        socket.create_connection(('127.0.0.1', port), timeout=5).close()
    assert node.alive
    code, got, _ = run_client(client, port, [MESH])       # a good client is served as before
    assert code == 0 and got['decoded']['/odom']['x'] == 1.25, got
    assert node.alive


def test_the_server_listens_on_127_0_0_1_only(server):
    node, _, port = server
    assert listeners(node.proc.pid) == [f'127.0.0.1:{port}']


def test_a_port_in_use_ends_the_node_with_one_line_and_status_2(server, tmp_path):
    _, _, port = server
    node = NodeProcess('foxglove_server', {'port': port}, env=ros_env(), run_dir=tmp_path).start()
    try:
        node.wait(60)
    finally:
        code = node.stop()
    err = node.log_text().strip()
    assert code == 2 and len(err.splitlines()) == 1 and f'cannot serve on 127.0.0.1:{port}' in err, err
