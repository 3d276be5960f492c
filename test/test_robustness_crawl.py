"""Robustness of cpg_gait and `aco-crawl crawl` (issue 10): no motion before /cmd_vel, the timeout, the domain."""
import time

import pytest
from geometry_msgs.msg import Twist
from sensor_msgs.msg import JointState

from aco_crawl.locomotion import icub
from aco_crawl.msgs.conversions import seconds_to_stamp

pytestmark = pytest.mark.timeout(120)
SHOULDER = icub.JOINTS.index('l_shoulder_pitch')


@pytest.fixture(scope='module')
def gait(tmp_path_factory):
    """cpg_gait alone (no input sync), fed /joint_states by the test at 40 Hz of stamps."""
    from aco_crawl.orchestrate import RosClient
    from aco_crawl.environment import ros_env
    from aco_crawl.process import NodeProcess
    from aco_crawl.topics import CMD_VEL, JOINT_COMMANDS, JOINT_STATES
    node = NodeProcess('cpg_gait', {'sync_inputs': False, 'cmd_vel_timeout': 0.5}, env=ros_env(),
                       run_dir=tmp_path_factory.mktemp('logs')).start()
    client = RosClient('robustness_gait_client')
    commands = client.subscribe(JointState, JOINT_COMMANDS)
    states = client.publisher(JointState, JOINT_STATES)
    cmd_vel = client.publisher(Twist, CMD_VEL)
    try:
        assert client.spin_until(lambda: states.get_subscription_count() and cmd_vel.get_subscription_count(), 30)
        yield client, node, commands, states, cmd_vel
    finally:
        client.close()
        assert node.stop() == 0


def _feed(gait, seconds, t0, cmd=None):
    """Publish states for ``seconds`` simulated s, each once the last is answered; the shoulder targets answered.

    In step with the gait's answers (at most 1 wall s each), so no answer is lost in a
    full queue however loaded the machine is, and /cmd_vel (every 4th state) comes
    about every 4 round trips, well within cmd_vel_timeout.
    """
    client, _, commands, states, cmd_vel = gait
    first = len(commands)
    for k in range(int(seconds * 40)):
        msg = JointState()
        msg.header.stamp = seconds_to_stamp(t0 + k / 40)
        msg.name = list(icub.JOINTS)
        msg.position = [0.0] * len(icub.JOINTS)
        if cmd is not None and k % 4 == 0:
            cmd_vel.publish(cmd)
        answered = len(commands)
        states.publish(msg)
        client.spin_until(lambda: len(commands) > answered, 1.0)
    client.spin_once(0.2)
    return [c.position[SHOULDER] for c in commands[first:]]


def test_no_motion_before_the_first_cmd_vel_then_a_stop_after_the_timeout(gait):
    client, node, _, _, _ = gait
    idle = _feed(gait, 4.0, 0.0)
    assert len(idle) > 150 and max(idle[-40:]) - min(idle[-40:]) < 1e-3, 'the gait moved without a /cmd_vel'
    forward = Twist()
    forward.linear.x = 0.1
    crawling = _feed(gait, 4.0, 4.0, forward)
    assert len(crawling) > 150 and max(crawling[-60:]) - min(crawling[-60:]) > 0.1, 'the gait did not crawl'
    time.sleep(0.7)                  # the publisher goes quiet for longer than cmd_vel_timeout
    _feed(gait, 2.0, 8.0)
    assert 'the gait stops' in node.log_text()
    _feed(gait, 1.0, 10.0, forward)
    assert '/cmd_vel again: the gait resumes' in node.log_text()


def test_crawl_gui_without_a_display_is_bad_input(monkeypatch, capsys):
    from aco_crawl.cli import main
    monkeypatch.delenv('DISPLAY', raising=False)
    monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
    assert main(['crawl', '--gui', '--seconds', '1']) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        'aco-crawl crawl: error: --gui needs a display (DISPLAY is not set); run without --gui']


class _FakeRun:
    domains = []

    def __init__(self, **kwargs):
        self.domains.append(kwargs['domain_id'])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def run(self, *args):
        return {'fell': False}


@pytest.mark.parametrize('argv, domain', [([], None), (['--domain', '7'], 7)])
def test_crawl_runs_on_a_private_domain_unless_told_and_says_which(monkeypatch, capsys, argv, domain):
    from aco_crawl import orchestrate
    from aco_crawl.cli import main
    from aco_crawl.environment import default_domain_id
    monkeypatch.setattr(orchestrate, 'CrawlRun', _FakeRun)
    monkeypatch.setenv('ROS_DOMAIN_ID', '5')          # the shell's domain is not used
    assert main(['crawl', '--json', *argv]) == 0
    expected = domain if domain is not None else default_domain_id()
    assert _FakeRun.domains[-1] == expected
    assert f'ROS domain {expected}' in capsys.readouterr().err
