"""The docs stay true: generated pages current, every parameter and option documented, every link whole."""
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from aco_crawl import docgen
from aco_crawl.environment import ros_env

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / 'README.md'
DOCS = sorted((ROOT / 'docs').glob('*.md'))
PAGES = [README, *DOCS]
#: The README is where one starts, not the reference (issue 15).
README_MAX_LINES = 250

LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)\)')
HEADING = re.compile(r'^#{1,6}\s+(.*?)\s*#*\s*$')
HTML_ID = re.compile(r'<a id="([^"]+)"')


def prose(text: str) -> str:
    """Return ``text`` without its fenced code blocks (links and headings are not read from code)."""
    return re.sub(r'^```.*?^```', '', text, flags=re.S | re.M)


def anchors(path: Path) -> set:
    """Return the anchors a page has: GitHub's slugs of its headings, and its explicit ``<a id>``."""
    text = path.read_text()
    found = set(HTML_ID.findall(text))
    for line in prose(text).splitlines():
        match = HEADING.match(line)
        if match:
            found.add(re.sub(r'[^\w\- ]', '', match.group(1).lower()).replace(' ', '-'))
    return found


def docs_text() -> str:
    return '\n'.join(page.read_text() for page in DOCS)


@pytest.mark.integration
@pytest.mark.timeout(600)
def test_nodes_md_is_what_the_nodes_say_now():
    """Every node started alone and asked: docs/nodes.md must be exactly what `make docs` writes now."""
    result = subprocess.run([sys.executable, '-m', 'aco_crawl.docgen', '--check'], cwd=ROOT, env=ros_env(),
                            capture_output=True, text=True, timeout=580)
    assert result.returncode == 0, f'{result.stderr[-1500:]}\n{result.stdout[-4000:]}'


def test_the_code_layout_lists_every_module_as_it_is_now():
    text = docgen.DEVELOPMENT_MD.read_text()
    assert text == docgen.with_layout(text), 'docs/development.md\'s code layout is stale: run make docs'


def test_every_parameter_of_params_yaml_is_documented_in_backticks():
    params = yaml.safe_load((ROOT / 'config' / 'params.yaml').read_text())
    text = docs_text()
    missing = sorted({f'{node}.{name}' for node, section in params.items()
                      for name in section['ros__parameters'] if f'`{name}`' not in text})
    assert missing == []


def test_every_aco_crawl_subcommand_and_option_is_in_cli_md():
    from aco_crawl.cli import build_parser
    cli_md = (ROOT / 'docs' / 'cli.md').read_text()
    parser = build_parser()
    subparsers = next(action for action in parser._actions if action.choices and hasattr(action, '_name_parser_map'))
    missing = []
    for name, sub in subparsers.choices.items():
        if f'## aco-crawl {name}' not in cli_md:
            missing.append(name)
        missing += [f'{name} {option}' for action in sub._actions for option in action.option_strings
                    if option.startswith('--') and option != '--help' and option not in cli_md]
    assert missing == []


def test_the_readme_is_short():
    lines = len(README.read_text().splitlines())
    assert lines <= README_MAX_LINES, f'README.md has {lines} lines: move the reference into docs/'


@pytest.mark.parametrize('page', PAGES, ids=lambda page: page.relative_to(ROOT).as_posix())
def test_every_relative_link_points_at_an_existing_file_and_anchor(page):
    broken = []
    for target in LINK.findall(prose(page.read_text())):
        if re.match(r'[a-z]+:', target):
            continue                                    # https:, mailto:
        path_part, _, anchor = target.partition('#')
        path = (page.parent / path_part).resolve() if path_part else page
        if not path.exists():
            broken.append(target)
        elif anchor and path.suffix == '.md' and anchor not in anchors(path):
            broken.append(target)
    assert broken == []


@pytest.mark.parametrize('page', PAGES, ids=lambda page: page.relative_to(ROOT).as_posix())
def test_no_page_cites_a_file_outside_the_repository_or_a_path_of_one_machine(page):
    text = page.read_text()
    assert 'DESIGN.md' not in text
    assert not re.search(r'(?<![\w.])/(work|root|home/\w+)/', text.replace('/home/me/', ''))
