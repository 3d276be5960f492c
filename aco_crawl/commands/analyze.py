"""Analyze a run's rosbag2 bag: plots of the board, the paths, the gait and the planner, and a summary.

BAG is a bag directory written by the recorder (``aco-crawl demo`` puts it in
DIR/bag). Writes board.png (obstacles and their changes, every planned path,
the trunk's trajectory), gait.png (footfall, CPG x and z, the four loads, the
steering states shaded) and convergence.png (the planner's best length per
generation of every request) into --out (default: the folder holding the bag),
and prints a short summary. A plot whose topics the bag lacks is skipped with
one line. Exit status: 0 done, 2 a missing or unreadable bag.
"""
import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='BAG', help='bag directory (or its .mcap file)')
    parser.add_argument('--out', metavar='DIR', help='folder for the plots (default: the folder holding the bag)')


def run(args) -> int:
    from aco_crawl.analysis.bag_report import analyze, format_summary
    from aco_crawl.bag import BagError
    from aco_crawl.commands import InputError, writable_folder

    if args.out is not None:
        writable_folder(args.out, f'--out {args.out}')
    try:
        report = analyze(args.bag, args.out)
    except BagError as error:
        raise InputError(str(error)) from None
    except OSError as error:                 # a bag file or the output folder out of reach
        raise InputError(str(error)) from None
    print(format_summary(report.summary))
    for note in report.notes:
        print(note)
    if report.plots:
        folder = next(iter(report.plots.values())).parent
        print(f'plots in {folder}: ' + ', '.join(path.name for path in report.plots.values()))
    return 0
