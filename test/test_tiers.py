"""The suite's tiers (aco_crawl.testing.tiers): a test is marked from what its code starts, and make check's guard.

The functions below are specimens the reader classifies, never run.
"""
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest

from aco_crawl import cli
from aco_crawl.orchestrate import CrossingRun, RosClient
from aco_crawl.process import NodeProcess
from aco_crawl.testing import load, tiers


def reader() -> tiers.Reader:
    return tiers.Reader(tiers.followed_in([Path(__file__).parent]))


def tiers_of(function):
    return tiers.with_implied(reader().tiers(function))


def starts_a_node():
    NodeProcess('grid_publisher').start()


def starts_a_node_through_a_helper():
    starts_a_node()


def joins_the_domain():
    with RosClient('specimen'):
        pass


def imports_and_starts_a_crawl():
    from aco_crawl.orchestrate import CrawlRun
    with CrawlRun():
        pass


def crosses_a_board():
    with CrossingRun() as run:
        run.start('board8')


def asks_a_class_attribute():
    return CrossingRun.restart_policy_of(['aco_planner'])


def runs_python():
    subprocess.run([sys.executable, '-c', 'pass'], check=True)


@contextmanager
def a_running_node():
    node = NodeProcess('grid_publisher').start()
    yield node
    node.stop()


def uses_a_running_node():
    with a_running_node():
        pass


def runs_a_load():
    load.toggle_load(seconds=0.1)


def runs_the_demo():
    assert cli.main(['demo', '--board', 'board8']) == 0


def refuses_the_demo():
    assert cli.main(['demo', '--board', 'no_such_board']) == 2


def refuses_the_demo_later():
    status = cli.main(['demo', '--start', '1,2'])
    assert status == 2


def refuses_a_crawl_option():
    with pytest.raises(SystemExit):
        cli.main(['crawl', '--seconds', 'many'])


def plans_in_this_process():
    assert cli.main(['plan', 'config/boards/board8.txt']) == 0


def checks_a_grid():
    from aco_crawl.planning.grid import MoveRules
    return MoveRules()


@pytest.mark.parametrize('specimen, expected', [
    (starts_a_node, {'integration'}), (starts_a_node_through_a_helper, {'integration'}),
    (joins_the_domain, {'integration'}), (imports_and_starts_a_crawl, {'integration'}),
    (runs_python, {'integration'}), (runs_a_load, {'integration'}), (uses_a_running_node, {'integration'}),
    (crosses_a_board, {'integration', 'crossing'}), (runs_the_demo, {'integration', 'crossing'}),
])
def test_a_test_that_starts_processes_is_marked_with_its_tier(specimen, expected):
    assert tiers_of(specimen) == expected


@pytest.mark.parametrize('specimen', [asks_a_class_attribute, refuses_the_demo, refuses_the_demo_later,
                                      refuses_a_crawl_option, plans_in_this_process, checks_a_grid])
def test_a_test_that_starts_nothing_is_left_unmarked(specimen):
    assert tiers_of(specimen) == set()


def test_under_the_guard_a_process_or_an_rclpy_context_is_refused_and_remembered():
    import rclpy
    tiers.tried(reset=True)
    with tiers.forbid_processes():
        with pytest.raises(tiers.ProcessForbidden, match='not marked integration'):
            subprocess.run([sys.executable, '-c', 'pass'])
        with pytest.raises(tiers.ProcessForbidden):
            rclpy.init()
        assert len(tiers.tried(reset=True)) == 2
    assert subprocess.run([sys.executable, '-c', 'pass']).returncode == 0      # restored after the block
