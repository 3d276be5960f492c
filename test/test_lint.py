"""The ament linters as tests, as in ros2/examples: flake8 and pep257 over the whole package.

Both run in-process on aco_crawl/, test/, bench/ and setup.py with the settings in
setup.cfg ([flake8] and [pydocstyle]); a failure lists every offending line.
"""
import configparser
from pathlib import Path

from ament_flake8.main import main_with_errors
from ament_pep257.main import generate_pep257_report
import pytest

ROOT = Path(__file__).resolve().parents[1]
PATHS = [str(ROOT / name) for name in ('aco_crawl', 'test', 'bench', 'setup.py')]
SETUP_CFG = ROOT / 'setup.cfg'


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(ROOT)          # ament_flake8 looks for AMENT_IGNORE under the working directory
    rc, errors = main_with_errors(argv=['--config', str(SETUP_CFG), *PATHS])
    if rc != 0:
        errors = [error.replace(f'{ROOT}/', '', 1) for error in errors]
        pytest.fail(f'{len(errors)} flake8 errors:\n' + '\n'.join(errors), pytrace=False)


@pytest.mark.pep257
@pytest.mark.linter
def test_pep257(monkeypatch):
    monkeypatch.chdir(ROOT)
    config = configparser.ConfigParser()
    config.read(SETUP_CFG)
    settings = config['pydocstyle']
    report = generate_pep257_report(
        PATHS, excludes=[], ignore='', select='', convention=settings['convention'],
        add_ignore=settings['add-ignore'], add_select='')
    errors = [f'{Path(name).relative_to(ROOT)}:{error["linenumber"]}: {error["message"]}'
              for name, file_errors in report for error in file_errors]
    if errors:
        pytest.fail(f'{len(errors)} pep257 errors:\n' + '\n'.join(errors), pytrace=False)
