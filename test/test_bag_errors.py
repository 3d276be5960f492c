"""A bag that cannot be read says why and how to mend it, in one line (aco-crawl analyze, python -m aco_crawl.bag)."""
import subprocess
import sys

import pytest
from geometry_msgs.msg import Twist
from rclpy.serialization import serialize_message

from aco_crawl import cli
from aco_crawl.bag import BagError, BagWriter, bag_info, read_bag, repair


@pytest.fixture
def bag(tmp_path):
    """Write a closed bag of 40 /cmd_vel messages, flushed one chunk per message."""
    path = tmp_path / 'bag'
    with BagWriter(path, flush_period_s=0.0) as writer:
        writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist')
        for i in range(40):
            twist = Twist()
            twist.linear.x = 0.01 * i
            writer.write('/cmd_vel', 1_000 * (i + 1), serialize_message(twist))
    return path


def cut_in_half(bag):
    mcap = next(bag.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])


def analyze(capsys, *args):
    status = cli.main(['analyze', *map(str, args)])
    return status, capsys.readouterr().err


def test_a_bag_cut_in_half_names_the_repair_and_the_repaired_bag_is_analysed(bag, tmp_path, capsys):
    cut_in_half(bag)
    status, err = analyze(capsys, bag, '--out', tmp_path / 'plots')
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert 'cut short or damaged' in err and f'python -m aco_crawl.bag repair {bag}' in err
    recovered = repair(bag)
    assert 0 < recovered < 40 and bag_info(bag)['message_count'] == recovered
    status, err = analyze(capsys, bag, '--out', tmp_path / 'plots')
    assert status == 0, err


def test_a_bag_without_its_metadata_file_names_that_file(bag, tmp_path, capsys):
    (bag / 'metadata.yaml').unlink()
    status, err = analyze(capsys, bag, '--out', tmp_path / 'plots')
    assert status == 2
    assert err.startswith(f'aco-crawl analyze: error: {bag / "metadata.yaml"} is missing: the bag was not closed')
    assert 'python -m aco_crawl.bag repair' in err
    with pytest.raises(BagError, match='metadata.yaml is missing'):
        list(read_bag(next(bag.glob('*.mcap'))))           # the .mcap file names its folder's metadata too


def test_a_folder_that_never_was_a_bag_is_said_so_without_advice_to_repair_it(tmp_path, capsys):
    (tmp_path / 'notes.txt').write_text('not a bag')
    status, err = analyze(capsys, tmp_path, '--out', tmp_path / 'plots')
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert err.strip() == f'aco-crawl analyze: error: {tmp_path} is not a bag: it holds neither a metadata.yaml nor ' \
                          'an .mcap file'


def test_the_bag_tool_repairs_a_cut_bag_from_the_command_line(bag):
    cut_in_half(bag)
    done = subprocess.run([sys.executable, '-m', 'aco_crawl.bag', 'repair', str(bag)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and 'messages recovered' in done.stdout, done.stderr


def test_output_into_a_closed_pipe_ends_quietly(bag, tmp_path):
    """``aco-crawl analyze BAG | head -1``: the reader is gone before the summary is printed."""
    proc = subprocess.Popen([sys.executable, '-m', 'aco_crawl.cli', 'analyze', str(bag), '--out',
                             str(tmp_path / 'plots')], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()                            # before the child has imported anything
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 141 and 'Traceback' not in err and 'BrokenPipe' not in err, err
