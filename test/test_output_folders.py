"""Every command that writes a folder or a file says in one line when it cannot, exit 2, never a traceback.

sysfs stands in for a read-only file system: no new folder under /sys, no file in /sys/kernel,
for root too (whose permissions a plain access check would not doubt).
"""
import pytest

from aco_crawl import cli
from aco_crawl.bag import BagWriter


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'bag'
    with BagWriter(path) as writer:
        writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist')
    return path


COMMANDS = {
    'demo': lambda out, bag: ['demo', '--board', 'corner4x3', '--out', out],
    'study': lambda out, bag: ['study', '--quick', '--only', '2.2', '--out', out],
    'analyze': lambda out, bag: ['analyze', str(bag), '--out', out],
    'plan': lambda out, bag: ['plan', 'config/boards/board8.txt', '--ants', '5', '--generations', '2',
                              '--plot', f'{out}/plan.png'],
}


@pytest.mark.parametrize('out', ['/sys/aco_crawl_new', '/sys/kernel'])
@pytest.mark.parametrize('command', sorted(COMMANDS))
def test_an_output_that_cannot_be_created_or_written_is_one_line_and_exit_2(command, out, bag, capsys, monkeypatch):
    from aco_crawl.paths import config_dir
    monkeypatch.chdir(config_dir().parent)
    status = cli.main(COMMANDS[command](out, bag))
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1 and f'aco-crawl {command}: error: cannot ' in err, err
