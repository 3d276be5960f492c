"""Subcommands of the aco-crawl CLI (plan, crawl, study, demo, analyze) and the argument types they share."""
import argparse
import math
import tempfile
import time
from pathlib import Path

BAD_INPUT = 2       # exit status of a usage error or bad input


class InputError(Exception):
    """Bad input from the user: reported as one line on stderr, exit status 2."""


def cell_arg(text: str):
    """Parse a cell ``X,Y`` (integers) for argparse."""
    parts = text.split(',')
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected X,Y with integer X and Y, not {text!r}') from None


def int_between(lo: int, hi: int, hi_text: str = ''):
    """Return an argparse type for a whole number from ``lo`` to ``hi`` (``hi_text`` names ``hi``)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f'must be between {lo} and {hi_text or hi}, not {value}')
        return value
    return parse


def finite_arg(text: str) -> float:
    """Parse a finite number for argparse."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be a finite number, not {text!r}')
    return value


def positive_arg(text: str) -> float:
    """Parse a positive finite number for argparse."""
    value = finite_arg(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f'must be a positive finite number, not {text!r}')
    return value


def new_out_dir(prefix: str) -> Path:
    """Return a folder under ./out/ that does not exist yet: ``out/<prefix>_<date>-<time>`` (``_2``, ``_3`` ...)."""
    base = Path('out') / f'{prefix}_{time.strftime("%Y%m%d-%H%M%S")}'
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f'{base.name}_{n}')
    return out


def writable_folder(path, name: str) -> Path:
    """Return the folder ``path``, created if missing, once a file could be made in it; InputError if not.

    ``name`` says what it is in the one-line error ('--out /x', 'the run folder /x'). A
    real write is tried: permissions do not tell root of a read-only file system.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f'{name}: exists and is not a folder')
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f'cannot create {name}: {error.strerror}') from None
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        raise InputError(f'cannot write in {name}: {error.strerror}') from None
    return path
