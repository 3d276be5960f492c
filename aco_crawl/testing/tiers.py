"""The suite's two tiers: which tests start processes (``integration``) or a whole crossing (``crossing``).

``make check`` runs every test that starts no process, ``make test`` every test. A test
is marked when it is collected (test/conftest.py), from its code: the source of the
test, of its fixtures and of every helper they call that is defined in a test module
or in ``aco_crawl.testing``, read for a call of what starts a process:

* ``integration``: a NodeProcess, NodeGroup, Session (CrawlRun, CrossingRun) or
  RosClient is made; a subprocess, a multiprocessing worker or an rclpy context is
  started (RosClient's DDS participant counts as the nodes' do); an ``aco-crawl``
  command that starts them runs in this process (``cli.main(['crawl', ...])``, demo,
  study), unless the test expects the command to refuse its input (``== 2``, or in
  ``pytest.raises(SystemExit)``: argparse's and the commands' checks come first); or
  a package function of :data:`PROCESS_FUNCTIONS` runs.
* ``crossing``: a CrossingRun is made or ``aco-crawl demo`` runs (it also is ``integration``).

What the reading misses, :func:`forbid_processes` catches: under ``make check``
(ACO_CRAWL_NO_PROCESSES=1) starting a process or an rclpy context raises
:class:`ProcessForbidden`, and the conftest fails the test that tried even if it
caught the error. The fix is here, in what the reading knows, not a mark by hand.
"""
import ast
import contextlib
import inspect
import os
import subprocess
import textwrap
from pathlib import Path
from typing import Callable, Dict, FrozenSet, Iterator, List, Optional, Set

INTEGRATION, CROSSING = 'integration', 'crossing'
#: Set by ``make check``: no test may start a process (forbid_processes).
NO_PROCESSES_ENV = 'ACO_CRAWL_NO_PROCESSES'

#: Classes that start node processes or join the DDS domain when made (their subclasses too).
PROCESS_CLASSES = {'aco_crawl.process.NodeProcess': INTEGRATION, 'aco_crawl.process.NodeGroup': INTEGRATION,
                   'aco_crawl.orchestrate.Session': INTEGRATION, 'aco_crawl.orchestrate.RosClient': INTEGRATION,
                   'aco_crawl.orchestrate.CrossingRun': CROSSING}
#: The same by name, for a class imported inside a function (the reading cannot resolve it).
PROCESS_NAMES = {'NodeProcess': INTEGRATION, 'NodeGroup': INTEGRATION, 'Session': INTEGRATION,
                 'CrawlRun': INTEGRATION, 'RosClient': INTEGRATION, 'CrossingRun': CROSSING}
#: Package functions that start processes: the study's (worker processes when jobs > 1; the report asks git).
PROCESS_FUNCTIONS = {'aco_crawl.analysis.study_runner.execute': INTEGRATION,
                     'aco_crawl.analysis.study.run_study': INTEGRATION}
#: Calls that start a process or a ROS context: any of these modules' (subprocess.run, multiprocessing.Pool)...
PROCESS_MODULES = ('subprocess', 'multiprocessing')
#: ... and these functions.
PROCESS_CALLS = ('rclpy.init', 'os.system', 'os.fork', 'os.posix_spawn', 'os.posix_spawnp')
#: ``aco-crawl`` commands that start processes: node processes (crawl, demo), workers and git (study).
COMMANDS = {'crawl': INTEGRATION, 'demo': CROSSING, 'study': INTEGRATION, 'campaign': CROSSING, 'view': INTEGRATION}
CLI_MAIN = 'aco_crawl.cli.main'
#: The CLI's exit status for bad input (commands.BAD_INPUT): a test expecting it ran nothing.
BAD_INPUT = 2


def _qualified(obj) -> Optional[str]:
    module, name = getattr(obj, '__module__', None), getattr(obj, '__qualname__', None)
    return f'{module}.{name}' if module and name else None


def _resolve(expr: ast.expr, scope: dict):
    """Return the object a dotted name (``a``, ``a.b.c``) stands for in ``scope``; None when it cannot tell."""
    parts: List[str] = []
    while isinstance(expr, ast.Attribute):
        parts.append(expr.attr)
        expr = expr.value
    if not isinstance(expr, ast.Name) or expr.id not in scope:
        return None
    obj = scope[expr.id]
    for part in reversed(parts):
        try:
            obj = getattr(obj, part)
        except Exception:               # a property that raises, a lazy attribute: cannot tell
            return None
    return obj


def _dotted(expr: ast.expr) -> str:
    parts: List[str] = []
    while isinstance(expr, ast.Attribute):
        parts.append(expr.attr)
        expr = expr.value
    return '.'.join([expr.id, *reversed(parts)]) if isinstance(expr, ast.Name) else ''


def _process_call(name: Optional[str]) -> Optional[str]:
    """INTEGRATION when the dotted ``name`` is a call of PROCESS_MODULES or PROCESS_CALLS."""
    if not name:
        return None
    if name in PROCESS_CALLS or any(name.startswith(module + '.') for module in PROCESS_MODULES):
        return INTEGRATION
    return None


def _command_tier(call: ast.Call) -> Optional[str]:
    """Return the tier of ``main([...])``: its command's, or integration when the command is not written out."""
    if not call.args:
        return None
    argv = call.args[0]
    while isinstance(argv, ast.BinOp):          # ['crawl', '--json'] + extra
        argv = argv.left
    if isinstance(argv, (ast.List, ast.Tuple)) and argv.elts and isinstance(argv.elts[0], ast.Constant):
        return COMMANDS.get(argv.elts[0].value)
    return INTEGRATION


def _expects_refusal(node: ast.AST) -> bool:
    """``... == 2`` (the CLI's bad input) or ``pytest.raises(SystemExit)``."""
    if isinstance(node, ast.Compare):
        return (len(node.ops) == 1 and isinstance(node.ops[0], ast.Eq)
                and isinstance(node.comparators[0], (ast.Constant, ast.Name))
                and getattr(node.comparators[0], 'value', getattr(node.comparators[0], 'id', None))
                in (BAD_INPUT, 'BAD_INPUT'))
    if isinstance(node, ast.withitem):
        expr = node.context_expr
        return (isinstance(expr, ast.Call) and _dotted(expr.func).endswith('raises') and bool(expr.args)
                and _dotted(expr.args[0]) == 'SystemExit')
    return False


class Reader:
    """Reads code for what starts processes; ``followed(obj)`` says which helpers to read as well."""

    def __init__(self, followed: Callable[[object], bool]):
        self.followed = followed
        self._tiers: Dict[int, FrozenSet[str]] = {}

    def tiers(self, obj) -> FrozenSet[str]:
        """Return the tiers of a function or class: what its code, and the helpers it calls, start."""
        key = id(obj)
        if key not in self._tiers:
            self._tiers[key] = frozenset()              # a helper that calls itself: no loop
            self._tiers[key] = frozenset(self._read(obj))
        return self._tiers[key]

    def _read(self, obj) -> Set[str]:
        obj = inspect.unwrap(getattr(getattr(obj, 'hypothesis', None), 'inner_test', obj))
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(obj)))
        except (OSError, TypeError, SyntaxError):
            return set()
        module = inspect.getmodule(obj)
        scope = dict(vars(module)) if module else {}
        scope.update(getattr(obj, '__globals__', {}))
        found: Set[str] = set()
        # status = main([...]) ... assert status == 2: the status of a refusal
        refused = {node.left.id for node in ast.walk(tree)
                   if isinstance(node, ast.Compare) and _expects_refusal(node) and isinstance(node.left, ast.Name)}
        self._walk(tree, scope, found, refused, refusing=False)
        return found

    def _walk(self, node: ast.AST, scope: dict, found: Set[str], refused: Set[str], refusing: bool) -> None:
        if isinstance(node, ast.With):
            refusing = refusing or any(_expects_refusal(item) for item in node.items)
        elif _expects_refusal(node):
            refusing = True
        elif isinstance(node, ast.Assign) and len(node.targets) == 1:
            refusing = refusing or (isinstance(node.targets[0], ast.Name) and node.targets[0].id in refused)
        if isinstance(node, ast.Call):
            found |= self._call(node, scope, refusing)
        for child in ast.iter_child_nodes(node):
            self._walk(child, scope, found, refused, refusing)

    def _call(self, call: ast.Call, scope: dict, refusing: bool) -> Set[str]:
        obj, name = _resolve(call.func, scope), _dotted(call.func)
        if (_qualified(obj) if obj is not None else name) in (CLI_MAIN, 'main', 'cli.main'):
            tier = None if refusing else _command_tier(call)
        elif obj is None:                   # imported inside the function, or a method: by its name
            tier = PROCESS_NAMES.get(name.rsplit('.', 1)[-1]) or _process_call(name)
        elif isinstance(obj, type) and any(_qualified(c) in PROCESS_CLASSES for c in obj.__mro__):
            return {PROCESS_CLASSES[q] for q in map(_qualified, obj.__mro__) if q in PROCESS_CLASSES}
        elif _qualified(obj) in PROCESS_FUNCTIONS:
            tier = PROCESS_FUNCTIONS[_qualified(obj)]
        elif _process_call(_qualified(obj)) or _process_call(name) or any(obj is f for f in _OS_CALLS):
            tier = INTEGRATION
        elif (inspect.isfunction(obj) or isinstance(obj, type)) and self.followed(obj):
            return set(self.tiers(obj))
        else:
            tier = None
        return {tier} if tier else set()


#: os's process calls as objects (their __module__ is posix).
_OS_CALLS = tuple(getattr(os, name.split('.')[1]) for name in PROCESS_CALLS
                  if name.startswith('os.') and hasattr(os, name.split('.')[1]))


def with_implied(tiers) -> Set[str]:
    """Add integration to a crossing: a crossing starts processes."""
    tiers = set(tiers)
    return tiers | {INTEGRATION} if CROSSING in tiers else tiers


def followed_in(folders: List[Path]) -> Callable[[object], bool]:
    """Follow the helpers defined in ``folders`` (the test folder) and in aco_crawl.testing."""
    roots = [str(Path(folder).resolve()) + os.sep for folder in folders]

    def followed(obj) -> bool:
        obj = inspect.unwrap(obj)                       # a @contextmanager helper: its own source
        module = getattr(obj, '__module__', '') or ''
        if module == __name__:
            return False
        if module.startswith('aco_crawl.testing'):
            return True
        try:
            source = str(Path(inspect.getsourcefile(obj)).resolve())
        except (TypeError, OSError):
            return False
        return any(source.startswith(root) for root in roots)
    return followed


# --- the runtime guard ------------------------------------------------------------------------------
class ProcessForbidden(RuntimeError):
    """A test started a process or an rclpy context where none may start (make check)."""


#: What the guarded calls tried, since the last :func:`tried` reset (the conftest fails the test on it).
_TRIED: List[str] = []


def tried(reset: bool = False) -> List[str]:
    """Return what was refused since the last reset (and reset if told)."""
    attempts = list(_TRIED)
    if reset:
        _TRIED.clear()
    return attempts


def _refuse(what: str):
    _TRIED.append(what)
    raise ProcessForbidden(f'{what}: this test starts a process but is not marked {INTEGRATION} '
                           f'({NO_PROCESSES_ENV}=1, make check, runs none); teach aco_crawl.testing.tiers '
                           'what starts it')


@contextlib.contextmanager
def forbid_processes() -> Iterator[None]:
    """Within the block, a subprocess, a multiprocessing worker or an rclpy context raises ProcessForbidden."""
    import multiprocessing.process
    import rclpy

    def no_child(popen, args, *rest, **kwargs):
        _refuse(f'subprocess {list(args) if not isinstance(args, (str, bytes)) else args}'[:300])

    def no_worker(process):
        _refuse(f'multiprocessing worker {process.name}')

    def no_context(*args, **kwargs):
        _refuse('rclpy.init (a DDS participant)')

    def no_system(command):
        _refuse(f'os.system {command!r}'[:300])

    patches = [(subprocess.Popen, '_execute_child', no_child),
               (multiprocessing.process.BaseProcess, 'start', no_worker),
               (rclpy, 'init', no_context), (os, 'system', no_system)]
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    for owner, name, replacement in patches:
        setattr(owner, name, replacement)
    try:
        yield
    finally:
        for owner, name, original in saved:
            setattr(owner, name, original)
