"""The simulator and cpg_gait nodes as real processes talking over DDS (loopback, private domain)."""
import os
import signal

import pytest

from aco_crawl.process import NodeProcess, ros_env

pytestmark = pytest.mark.timeout(120)


def test_two_nodes_crawl_forward_over_dds():
    from aco_crawl.orchestrate import CrawlRun
    with CrawlRun(domain_id=int(os.environ['ROS_DOMAIN_ID'])) as crawl:
        result = crawl.run(6.0, 0.1, 0.0, timeout=60.0)
    # The gait's figures are bench_crawl.py's business; here: the loop closes over DDS and moves the robot.
    assert result['sim_s'] >= 5.9
    assert result['speed_mps'] > 0.04, result
    assert result['distance_m'] > 0.2, result


def test_lockstep_runs_repeat_exactly():
    from aco_crawl.orchestrate import CrawlRun
    runs = []
    for _ in range(2):
        with CrawlRun(domain_id=int(os.environ['ROS_DOMAIN_ID'])) as crawl:
            result = crawl.run(2.0, 0.1, 0.2, timeout=60.0)
        runs.append({k: v for k, v in result.items() if k not in ('wall_s', 'real_time_factor')})
    assert runs[0] == runs[1]
    assert runs[0]['distance_m'] > 0.05


@pytest.mark.parametrize('name, params, sig', [
    ('simulator', {'real_time_factor': 0.0, 'default_board': 'none'}, signal.SIGTERM),
    ('cpg_gait', {}, signal.SIGINT)])
def test_node_stops_cleanly_on_a_signal(name, params, sig, tmp_path):
    node = NodeProcess(name, params, env=ros_env(int(os.environ['ROS_DOMAIN_ID'])), run_dir=tmp_path).start()
    assert node.wait(4.0) is None, f'{name} exited early: {node.log_text()}'   # still running after 4 s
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
