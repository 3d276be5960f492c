"""The ``aco-crawl`` command line: one subcommand per module in aco_crawl.commands."""
import argparse
import importlib
import os
import sys

from aco_crawl.commands import BAD_INPUT, InputError

# name -> module; each module has add_arguments(parser) and run(args) -> exit status.
# Modules import their heavy dependencies inside run(); add_arguments imports only the
# cores' vocabularies (presets, objectives, corner rules) for the choices.
COMMANDS = {
    'plan': 'aco_crawl.commands.plan',
    'crawl': 'aco_crawl.commands.crawl',
    'study': 'aco_crawl.commands.study',
    'analyze': 'aco_crawl.commands.analyze',
    'demo': 'aco_crawl.commands.demo',
    'campaign': 'aco_crawl.commands.campaign',
    'view': 'aco_crawl.commands.view',
}


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message):
        self.exit(BAD_INPUT, f'{self.prog}: error: {message}\n')


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog='aco-crawl', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        cmd = sub.add_parser(name, help=module.__doc__.splitlines()[0],
                             description=module.__doc__)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run, _prog=cmd.prog)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        status = args._run(args)
        sys.stdout.flush()                        # a closed pipe is found here, not at exit
    except InputError as error:
        print(f'{args._prog}: error: {error}', file=sys.stderr)
        status = BAD_INPUT
    except KeyboardInterrupt:
        status = 130
    except BrokenPipeError:                       # the reader left (| head): no traceback, nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        status = 141                              # 128 + SIGPIPE, as a shell reports it
    return int(status or 0)


def orchestrate(argv=None) -> int:
    """``ros2 run aco_crawl orchestrate [--board FILE] ...``: the same as ``aco-crawl demo``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if '--ros-args' in argv:                      # ros2 run may append --ros-args ...: not ours
        argv = argv[:argv.index('--ros-args')]
    return main(['demo', *argv])


if __name__ == '__main__':
    sys.exit(main())
