"""Subcommands of the aco-crawl CLI (plan, crawl, study, demo, analyze) and the argument types they share."""
import argparse
import math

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
