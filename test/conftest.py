"""Test-wide setup: DDS discovery on loopback only, a private domain for this run, and the two tiers.

Every test that starts a process is marked ``integration`` (a whole crossing also
``crossing``) as it is collected, from its code (aco_crawl.testing.tiers), so
``make check`` runs the others alone: ``pytest -m "not integration and not crossing"``
with ACO_CRAWL_NO_PROCESSES=1, under which a test that starts a process anyway fails.
"""
import contextlib
import os
from pathlib import Path

import pytest

from aco_crawl.campaign.run import domain_id
from aco_crawl.environment import LOCALHOST_ENV, default_domain_id, with_fastdds_profile
from aco_crawl.testing import tiers

os.environ.update(LOCALHOST_ENV)
with_fastdds_profile(os.environ)      # the tests' own rclpy nodes heartbeat as the node processes do
# A domain of our own, so parallel runs on one machine do not see each other. Each pytest-xdist
# worker (make test runs two) holds one for its whole run with the campaign's machine-wide lock
# (campaign.run.domain_id), which no other worker, test run or campaign crossing then takes.
if os.environ.get('PYTEST_XDIST_WORKER'):
    _DOMAIN = contextlib.ExitStack()
    os.environ['ROS_DOMAIN_ID'] = str(_DOMAIN.enter_context(domain_id()))
else:
    os.environ.setdefault('ROS_DOMAIN_ID', str(default_domain_id()))
os.environ.setdefault('PYTHONUNBUFFERED', '1')

TEST_DIR = Path(__file__).resolve().parent
NO_PROCESSES = os.environ.get(tiers.NO_PROCESSES_ENV) == '1'


def tiers_of(item, reader: tiers.Reader):
    """Return the tiers of a test: its function's and its fixtures' (those of this folder)."""
    found = set(reader.tiers(item.function)) if hasattr(item, 'function') else set()
    for defs in getattr(item, '_fixtureinfo').name2fixturedefs.values():
        for fixture in defs:
            if reader.followed(fixture.func):
                found |= reader.tiers(fixture.func)
    return tiers.with_implied(found)


def shares_a_module_fixture(item) -> bool:
    """Whether ``item`` uses a fixture of its own module that lives for the module (a crossing's bag, a node)."""
    module = getattr(item, 'module', None)
    return any(fixture.scope in ('module', 'package', 'session') and fixture.func.__module__ == module.__name__
               for defs in getattr(item, '_fixtureinfo').name2fixturedefs.values() for fixture in defs)


#: The order the modules run in: those with a whole crossing first, then those starting processes, then the rest.
RANK = {tiers.CROSSING: 0, tiers.INTEGRATION: 1}


def pytest_collection_modifyitems(config, items):
    """Mark the tiers; under pytest-xdist, keep a module's shared fixture on one worker and start the longest first.

    ``make test`` runs two workers with ``--dist loadgroup --no-loadscope-reorder``:
    the tests of a module that share a module-scoped fixture form one group (an
    xdist_group), so the fixture (a crossing, a node, a campaign) runs once, not on
    each worker; and the modules that cross come first, those that start processes
    next, so the two workers do not end with one long crossing running alone. The
    order is the same on every worker (xdist requires it) and keeps each module's
    tests together (a module fixture is never set up twice on one worker).
    """
    reader = tiers.Reader(tiers.followed_in([TEST_DIR]))
    rank = {}
    for item in items:
        for tier in sorted(tiers_of(item, reader)):
            item.add_marker(tier)
        module = getattr(item, 'module', None)
        if module is not None and shares_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(module.__name__))
        marks = {mark.name for mark in item.iter_markers()}          # read, and set by hand (pytestmark)
        rank[module] = min([rank.get(module, len(RANK))] + [RANK[tier] for tier in marks if tier in RANK])
    items.sort(key=lambda item: rank[getattr(item, 'module', None)])


@pytest.fixture(scope='session', autouse=NO_PROCESSES)
def _processes_forbidden():
    # matplotlib builds its font cache the first time it is imported on a machine, with fc-list: in a
    # fresh venv every plotting test failed under make check until the cache was there. Built first.
    import matplotlib.font_manager  # noqa: F401
    with tiers.forbid_processes():
        yield


@pytest.fixture(autouse=NO_PROCESSES)
def _no_process_started(_processes_forbidden):
    """Under make check a test that tried to start a process fails, even one that caught the refusal."""
    tiers.tried(reset=True)
    yield
    attempts = tiers.tried(reset=True)
    if attempts:
        pytest.fail(f'{len(attempts)} refused: {attempts[0]}', pytrace=False)


@pytest.fixture
def usage_error(capsys):
    """Check a module's ``main(argv)``: it exits 2 with ``message`` on its last stderr line, no traceback."""
    def check(main, argv, message):
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert message in err[-1] and 'Traceback' not in '\n'.join(err)
    return check
