"""View a run's bag in Rerun's web viewer: the board, the robot, the path, the pheromone, the loads, on its timeline.

BAG is a bag directory written by the recorder (``aco-crawl demo`` puts it in
DIR/bag) or its .mcap file. Writes the Rerun recording DIR/run.rrd next to the
bag (or --rrd FILE), then serves it with the ``rerun`` executable of the
rerun-sdk wheel on 127.0.0.1 only (the web viewer on --web-port, its gRPC
server on --port; free ports by default) and prints the URL to open, until
Ctrl-C. --no-serve only writes the recording. No ROS and no network are
needed. Exit status: 0 done (also after Ctrl-C), 2 a missing or unreadable bag
or a port that cannot be served.
"""
import argparse
import signal
import sys
from pathlib import Path

from aco_crawl.commands import InputError, writable_folder


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a port number: {text!r}') from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f'a port is 0..65535, not {value}')
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='BAG', help='bag directory (or its .mcap file)')
    parser.add_argument('--rrd', metavar='FILE', help='the recording to write (default: run.rrd next to the bag)')
    parser.add_argument('--no-serve', action='store_true', help='write the recording only, serve nothing')
    parser.add_argument('--port', type=_port, default=0, metavar='N',
                        help="the viewer's gRPC port on 127.0.0.1 (default 0: a free port)")
    parser.add_argument('--web-port', type=_port, default=0, metavar='N',
                        help="the web viewer's HTTP port on 127.0.0.1 (default 0: a free port)")


def default_rrd(bag: Path) -> Path:
    """Return run.rrd in the folder holding the bag (its directory, or the .mcap file's directory)."""
    folder = bag.parent if bag.suffix == '.mcap' and bag.is_file() else bag
    return folder.resolve().parent / 'run.rrd'


def _stop_on_signals() -> None:
    """Make SIGINT (also where it was ignored, as in a shell's background job) and SIGTERM stop the server."""
    def handler(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def run(args) -> int:
    bag = Path(args.bag)
    if not bag.exists():
        raise InputError(f'no bag at {bag}')
    rrd = Path(args.rrd) if args.rrd else default_rrd(bag)
    write_recording(bag, rrd, sys.stdout)
    if args.no_serve:
        return 0
    return serve(rrd, args.web_port, args.port, sys.stdout)


def write_recording(bag: Path, rrd: Path, stream) -> None:
    """Write the Rerun recording ``rrd`` of ``bag`` and say what it drew on ``stream``; InputError in one line."""
    from aco_crawl.analysis.rerun_view import write_rrd
    from aco_crawl.bag import BagError

    writable_folder(rrd.parent, f'the folder of {rrd}')
    try:
        summary = write_rrd(bag, rrd)
    except BagError as error:
        raise InputError(str(error)) from None
    except OSError as error:
        raise InputError(f'{error.filename or rrd}: {error.strerror}') from None
    drawn = ', '.join(f'{topic} {count}' for topic, count in sorted(summary.drawn.items())) or 'nothing'
    print(f'wrote {rrd} ({summary.duration_s:.1f} s of the run; drawn: {drawn})', file=stream)
    for line in summary.skipped[:5]:
        print(f'skipped {line}', file=stream)
    if len(summary.skipped) > 5:
        print(f'skipped {len(summary.skipped) - 5} more messages it could not draw', file=stream)


def serve(rrd: Path, web_port: int, grpc_port: int, stream) -> int:
    """Serve ``rrd`` in Rerun's web viewer on 127.0.0.1 until Ctrl-C (0), or until the server ends by itself (1).

    The URL to open goes to ``stream``; a port that cannot be served is an InputError.
    """
    from aco_crawl.analysis.rerun_view import RerunServer, ServeError

    server = RerunServer(rrd, web_port=web_port, grpc_port=grpc_port)
    _stop_on_signals()
    try:
        server.start()
    except ServeError as error:
        raise InputError(str(error)) from None
    try:
        print(f'serving on 127.0.0.1: open {server.url}  (Ctrl-C to stop)', file=stream)
        stream.flush()
        status = server.wait()
        print(f'the viewer server ended (exit status {status}); its log is {server.log}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        server.stop()
