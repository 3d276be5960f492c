"""Subcommands of the aco-crawl CLI (plan, crawl, study)."""

BAD_INPUT = 2       # exit status of a usage error or bad input


class InputError(Exception):
    """Bad input from the user: reported as one line on stderr, exit status 2."""
