"""The simulator and cpg_gait nodes as real processes talking over DDS (loopback, private domain)."""
import math
import os
import signal

import pytest

from aco_crawl.environment import ros_env

from aco_crawl.process import NodeProcess, wait_until

pytestmark = pytest.mark.timeout(120)

LIMBS = ('LA', 'RA', 'LL', 'RL')


@pytest.fixture(scope='class')
def default_crawl():
    """Yield (the 8 s summary, the simulator's last ground-truth status, the run crawling on).

    Class-scoped: TestOneDefaultCrawl's tests share it, and its nodes stop at the end of the class.
    """
    from aco_crawl.orchestrate import CrawlRun
    with CrawlRun(domain_id=int(os.environ['ROS_DOMAIN_ID'])) as crawl:
        result = crawl.run(8.0, 0.1, 0.0, timeout=90.0)
        yield result, crawl.ground_truth_status, crawl


class TestOneDefaultCrawl:
    """One 8 s lockstep crawl on the default parameters, shared; after its summary it crawls on for the gait switch.

    Its nodes stop at the end of the class, before the next test starts nodes on the same domain.
    """

    def test_two_nodes_crawl_forward_over_dds(self, default_crawl):
        result, _, _ = default_crawl
        # The gait's figures are bench_crawl.py's business; here: the loop closes over DDS and moves the robot.
        assert result['sim_s'] >= 7.9
        assert result['speed_mps'] > 0.04, result
        assert result['distance_m'] > 0.2, result

    def test_the_simulator_reports_a_crawl_on_hands_and_knees_within_the_joint_limits(self, default_crawl):
        from diagnostic_msgs.msg import DiagnosticStatus
        result, status, _ = default_crawl
        assert status is not None, 'no ground truth on /diagnostics'
        assert (status.name, status.hardware_id) == ('simulator: crawl ground truth', 'iCub (PyBullet)')
        assert status.level == DiagnosticStatus.OK, status.message
        # The report covers this run, the settle excluded, up to its last odometry sample.
        assert result['sim_s'] <= result['ground_truth_s'] <= result['sim_s'] + 0.51, result
        shares = result['limbs_down_share']
        assert len(shares) == 5 and math.isclose(sum(shares), 1.0, abs_tol=1e-3), shares
        assert result['two_plus_down_share'] >= 0.9, result
        assert result['clipped_share'] == 0.0, result
        assert not result['fell'], result
        assert set(result['stance_slip_median_mps']) == set(LIMBS)
        assert all(0.0 <= v < 0.1 for v in result['stance_slip_median_mps'].values()), result
        assert result['stance_slip_median_max_mps'] == max(result['stance_slip_median_mps'].values())
        assert 0.5 < result['normal_force_p95_bw'] < 3.0, result          # the robot's weight is on the floor
        assert result['stride_hz'] > 0.2 and 0.0 < result['duty_factor'] < 1.0, result   # it steps
        assert result['power_w'] > 0.0 and result['cost_of_transport'] > 0.0, result
        assert result['torque_cap_worst']['joint'] and 0.0 <= result['torque_cap_worst']['share'] <= 1.0
        assert 0.0 <= result['feet_down_share'] <= 1.0 and 0.0 <= result['diagonal_pair_share'] <= 1.0

    def test_the_gaits_commands_name_every_joint_and_its_state_follows_its_layout(self, default_crawl):
        import numpy as np
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from aco_crawl.locomotion import icub
        from aco_crawl.msgs.conversions import stamp_seconds
        from aco_crawl.nodes.cpg_gait import STATE_FIELDS
        _, _, crawl = default_crawl
        commands = crawl.client.subscribe(JointState, 'joint_commands')
        states = crawl.client.subscribe(Float64MultiArray, 'cpg_state')
        crawl.advance(crawl.samples[-1]['t'] - crawl.samples[0]['t'] + 1.0)      # kept serialised (msgs.packed)
        assert len(commands) >= 10 and len(states) >= 10          # (the client subscribes meanwhile)
        stamps = [stamp_seconds(c.header.stamp) for c in commands]
        assert stamps == sorted(stamps) and stamps[-1] > stamps[0]
        for command in commands[-5:]:
            assert command.name == list(icub.JOINTS) and len(command.position) == len(icub.JOINTS)
            assert np.all(np.isfinite(command.position)) and len(command.velocity) == len(command.effort) == 0
        assert len({tuple(c.position) for c in commands}) > 1                  # refilled every state
        state = states[-1]
        assert [d.label for d in state.layout.dim] == ['cell:LA,RA,LL,RL', 'field:' + ','.join(STATE_FIELDS)]
        table = np.array(state.data).reshape(4, len(STATE_FIELDS))
        column = {field: table[:, k] for k, field in enumerate(STATE_FIELDS)}
        assert np.all(column['m'] > 0.0) and np.all(column['omega'] > 0.0) and np.all(column['load'] >= 0.0)
        assert column['load'].sum() > 100.0                                    # the robot's weight, in N

    def test_the_gait_switches_to_walk_by_a_parameter_set_while_crawling(self, default_crawl):
        _, _, crawl = default_crawl                     # trotting since t = 0
        crawled = crawl.samples[-1]['t'] - crawl.samples[0]['t']
        switched = crawl.client.set_parameters('cpg_gait', {'gait': 'walk'})['gait']
        unknown = crawl.client.set_parameters('cpg_gait', {'gait': 'gallop'})['gait']
        read_only = crawl.client.set_parameters('cpg_gait', {'omega_stance': 3.0})['omega_stance']
        crawl.advance(crawled + 6.0)
        result = crawl.finish()
        log = crawl.gait.log_text()
        assert switched.successful, switched.reason
        assert not unknown.successful and 'unknown gait' in unknown.reason
        assert not read_only.successful and 'start-up' in read_only.reason   # read once: refused, not ignored
        assert 'gait switched from trot to walk' in log, log
        assert result['sim_s'] >= crawled + 5.9 and not result['fell'], result


def test_lockstep_runs_repeat_exactly():
    from aco_crawl.orchestrate import CrawlRun
    runs = []
    for _ in range(2):
        with CrawlRun(domain_id=int(os.environ['ROS_DOMAIN_ID'])) as crawl:
            result = crawl.run(2.0, 0.1, 0.2, timeout=60.0)
        timing = ('wall_s', 'real_time_factor', 'physics_real_time_factor', 'state_budget_ms')   # the machine's
        runs.append({k: v for k, v in result.items() if k not in timing})
    assert runs[0] == runs[1]
    assert runs[0]['distance_m'] > 0.05


@pytest.mark.parametrize('name, params, sig, up', [
    ('simulator', {'real_time_factor': 0.0, 'default_board': 'none'}, signal.SIGTERM, 'simulating the iCub'),
    ('cpg_gait', {}, signal.SIGINT, 'gait, load feedback')])
def test_node_stops_cleanly_on_a_signal(name, params, sig, up, tmp_path):
    node = NodeProcess(name, params, env=ros_env(int(os.environ['ROS_DOMAIN_ID'])), run_dir=tmp_path).start()
    # up (its start-up line logged) and spinning half a second later
    assert wait_until(lambda: up in node.log_text() or not node.alive, 30.0), f'{name} not up: {node.log_text()}'
    assert node.wait(0.5) is None, f'{name} exited early: {node.log_text()}'
    os.killpg(node.proc.pid, sig)
    assert node.wait(10.0) == 0
    assert 'Traceback' not in node.log_text()


@pytest.mark.parametrize('name, param', [('cpg_gait', {'gait': 'gallop'}),
                                         ('cpg_gait', {'omega_stance': -1.0}),
                                         ('simulator', {'time_step': 0.5})])
def test_bad_parameter_is_one_line_and_exit_2(name, param, tmp_path):
    node = NodeProcess(name, param, env=ros_env(int(os.environ['ROS_DOMAIN_ID'])), run_dir=tmp_path).start()
    code = node.wait(30.0)
    lines = [ln for ln in node.log_text().splitlines() if ln.strip() and 'pybullet build time' not in ln]
    assert code == 2
    assert len(lines) == 1 and 'error' in lines[0], lines
    assert node.error_line() == lines[0]
