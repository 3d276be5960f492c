"""Write docs/nodes.md from the nodes themselves, so its tables cannot drift from the code.

Each node is started alone as a process (``python -m aco_crawl.nodes.<name>``,
``process.NodeProcess``, with its declared defaults: no params file) on a
private ROS domain, in a temporary folder (the recorder's default bag goes
there), and asked over ROS what ``ros2 param describe`` and ``ros2 node info``
would show: every parameter (rcl_interfaces ListParameters, DescribeParameters,
GetParameters: name, type, default, range, read-only, description) and every
topic it publishes or subscribes to, service it serves and client it holds
(the ROS graph; latched = transient-local durability). The text around the
tables is the node module's docstring and its Node class's, plus the short
notes of :data:`NOTES` (a note on an interface a node no longer has fails the
run)::

    python -m aco_crawl.docgen            # make docs: rewrite docs/nodes.md
    python -m aco_crawl.docgen --check    # exit 1, with a diff, if docs/nodes.md is stale
"""
import argparse
import ast
import contextlib
import difflib
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from aco_crawl.environment import ros_env

#: The nodes, in the order of the data flow (setup.py's executables).
NODES = ('grid_publisher', 'aco_planner', 'simulator', 'cpg_gait', 'steering', 'recorder')
#: Where the docs are: the source tree's docs/ folder.
DOCS_DIR = Path(__file__).resolve().parent.parent / 'docs'
NODES_MD = DOCS_DIR / 'nodes.md'
#: Parameters every rclpy node declares by itself: listed once, not per node.
BUILT_IN = ('use_sim_time', 'start_type_description_service')
#: Topics every rclpy node has.
BUILT_IN_TOPICS = ('/rosout', '/parameter_events')
#: Wall seconds a node may take to come up (the simulator builds its world first).
STARTUP_TIMEOUT_S = 120.0
#: The ROS graph is read until it has not changed for this long (discovery is asynchronous).
GRAPH_SETTLE_S = 1.5

#: The narrative page of each node.
SEE_ALSO = {
    'grid_publisher': '[formats.md](formats.md) (maps and scenarios), [crossing.md](crossing.md)',
    'aco_planner': '[planner.md](planner.md)',
    'simulator': '[crawl.md](crawl.md), [reliability.md](reliability.md)',
    'cpg_gait': '[crawl.md](crawl.md)',
    'steering': '[crossing.md](crossing.md)',
    'recorder': '[reliability.md](reliability.md) (the recorder), [formats.md](formats.md) (bags)',
}

#: What an interface means, where its name and type do not say it: {node: {interface: note}}.
NOTES: Dict[str, Dict[str, str]] = {
    'grid_publisher': {
        '/map': 'republished on every change; cell (x, y) is 0 (free) or 100 (obstacle), the origin the '
                "map's lower-left corner",
        '/clicked_point': 'toggles the obstacle under the point (RViz "Publish Point")',
    },
    'aco_planner': {
        '/plan': 'start and goal poses in the map frame become cells; the start yaw is the heading (an '
                 'all-zero quaternion: any); `tolerance` (m) moves an occupied goal to the nearest free cell '
                 'within it; failure: an empty path',
        '/planned_path': 'cell centres, each pose facing its next move',
        '/planner_convergence': 'the generation-best objective per generation of the last request (NaN where '
                                'no ant arrived), for `aco-crawl analyze`',
        '/map': 'the planner always plans on the latest map',
    },
    'simulator': {
        '/map': "the board (until it arrives: `default_board`); a larger one than `max_map_cells` is refused",
        '/joint_commands': 'position targets; torque-capped, speed-limited, clipped to the joint limits '
                           '(counted); unknown names and non-finite positions refused',
        '/push': 'a force (N, map frame, at most 700 N) on the trunk for `push_duration`',
        '/teleport': 'the whole robot moved rigidly there (map frame; posture and velocities kept; an unset '
                     'orientation keeps the heading); refused with the reason: non-finite, another frame, off '
                     'the board, into a box or the wall',
        '/odom': 'trunk pose in `map` (child `base_link`: x forward, z out of the back), twist in `base_link`',
        '/load/l_hand': 'filtered normal contact force in `wrench.force.z` (also `r_hand`, `l_knee`, `r_knee`)',
        '/clock': 'simulated time',
        '/diagnostics': 'the crawl ground truth, every `diagnostics_period` (see crawl.md)',
        '/collisions': 'the point of each new contact with a wall or a box',
    },
    'cpg_gait': {
        '/cmd_vel': '`linear.x` (m/s) starts, stops and scales the crawl, `angular.z` (rad/s) turns',
        '/odom': 'heading hold',
        '/joint_commands': 'one per `/joint_states`',
        '/cpg_state': '4 cells x (x, z, omega, m, u, mode, y, load), for plots',
    },
    'steering': {
        '/plan': 'asynchronous, `plan_timeout_s`; never blocks a callback',
        '/map': 'a change may trigger a replan',
        '/goal_pose': 'a new goal (RViz "2D Goal Pose"); another frame than the map\'s is refused',
        '/cmd_vel': 'zero when not moving and when the node stops',
        '/steering_state': 'the state (`locomotion.steering.State`), on every change',
    },
    'recorder': {},
}

PARAMETER_TYPES = {1: 'bool', 2: 'integer', 3: 'double', 4: 'string', 5: 'byte[]', 6: 'bool[]',
                   7: 'integer[]', 8: 'double[]', 9: 'string[]'}
#: The bounds ros_common.declare puts on a side left open.
OPEN_BOUNDS = (-2**31, 2**31 - 1, -1e300, 1e300)

INTRO = """\
# Nodes

<!-- Generated by `make docs` (python -m aco_crawl.docgen) from the running nodes: do not edit. -->

Every node is one executable: `ros2 run aco_crawl <node>` on a colcon build, and the
same name on the venv's PATH (`.venv/bin/<node>`). This page is what the nodes say about
themselves when each is started alone with its declared defaults (`ros2 param describe`,
`ros2 node info`); `config/params.yaml` holds the same defaults, loadable with
`--ros-args --params-file config/params.yaml`.

- Topic and service names are relative (`aco_crawl/topics.py` holds every name and one QoS
  profile per topic): a namespace or a remap moves them all (`--ros-args -r __ns:=/icub`
  gives `/icub/odom`, ...). Only `/clock` stays global (rclpy's `use_sim_time` listens on it).
  Latched: reliable and transient local, a late subscriber gets the last message.
- A bad parameter or input file ends a node with one line on stderr and exit status 2;
  SIGINT and SIGTERM end it cleanly with status 0 (steering publishes a zero `/cmd_vel` first).
- A parameter that is not read-only can be set while the node runs (`ros2 param set`) unless
  the node's text below says it refuses it; a refused value comes back with the reason.
- Every node also has rclpy's own {built_in}.
"""


def _md(text: str) -> str:
    """Docstring (reStructuredText) to Markdown: ``x`` is `x`."""
    return text.replace('``', '`')


def _cell(text: str) -> str:
    return str(text).replace('|', '\\|').replace('\n', ' ')


def docstrings(name: str) -> List[str]:
    """Return the node module's docstring and its Node classes' (read from the source, not imported)."""
    source = (Path(__file__).resolve().parent / 'nodes' / f'{name}.py').read_text()
    tree = ast.parse(source)
    texts = [ast.get_docstring(tree) or '']
    for item in tree.body:
        if isinstance(item, ast.ClassDef) and any(ast.unparse(base).endswith('Node') for base in item.bases):
            texts.append(ast.get_docstring(item) or '')
    return [_md(text) for text in texts if text]


def format_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return 'NaN' if math.isnan(value) else repr(value)
    if isinstance(value, str):
        return repr(value) if value == '' else value
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(format_value(v) for v in value) + ']'
    return str(value)


def format_range(descriptor) -> str:
    ranges = list(descriptor.integer_range) or list(descriptor.floating_point_range)
    if not ranges:
        return ''
    lo, hi = ranges[0].from_value, ranges[0].to_value
    lo_open, hi_open = lo in OPEN_BOUNDS[::2], hi in OPEN_BOUNDS[1::2]
    if lo_open and hi_open:
        return ''
    if lo_open:
        return f'≤ {format_value(hi)}'
    if hi_open:
        return f'≥ {format_value(lo)}'
    return f'{format_value(lo)} … {format_value(hi)}'


class NodeReport:
    """What one running node says about itself: parameters and interfaces."""

    def __init__(self, name: str):
        self.name = name
        self.parameters: List[dict] = []
        #: kind ('publishes', 'subscribes', 'service', 'client') -> [(name, type, latched)]
        self.interfaces: Dict[str, List[tuple]] = {}


def _graph(client, name: str) -> Dict[str, List[tuple]]:
    node = client.node
    own = f'/{name}/'
    kinds = {
        'publishes': node.get_publisher_names_and_types_by_node(name, '/'),
        'subscribes': node.get_subscriber_names_and_types_by_node(name, '/'),
        'service': node.get_service_names_and_types_by_node(name, '/'),
        'client': node.get_client_names_and_types_by_node(name, '/'),
    }
    graph = {}
    for kind, entries in kinds.items():
        rows = []
        for topic, types in sorted(entries):
            if topic in BUILT_IN_TOPICS or topic.startswith(own):
                continue
            latched = False
            if kind == 'publishes':
                from rclpy.qos import DurabilityPolicy
                latched = any(info.node_name == name and info.qos_profile.durability
                              == DurabilityPolicy.TRANSIENT_LOCAL
                              for info in node.get_publishers_info_by_topic(topic))
            rows.append((topic, ', '.join(types), latched))
        graph[kind] = rows
    return graph


def ask(name: str, domain_id: int, run_dir: Path) -> NodeReport:
    """Start node ``name`` alone on ``domain_id`` and return what it says; RuntimeError if it does not come up."""
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python

    from aco_crawl.orchestrate import RosClient
    from aco_crawl.process import NodeProcess

    report = NodeReport(name)
    node = NodeProcess(name, env=ros_env(domain_id), run_dir=run_dir)
    with contextlib.chdir(run_dir):          # the recorder's default bag, bag_<date>, goes there
        node.start()
    try:
        with RosClient(f'docgen_{name}', domain_id=domain_id) as client:
            deadline = time.monotonic() + STARTUP_TIMEOUT_S
            listed = None
            while listed is None:
                if not node.alive:
                    raise RuntimeError(f'{name} {node.exit_text()}: {node.error_line()}')
                if time.monotonic() > deadline:
                    raise RuntimeError(f'{name} not up within {STARTUP_TIMEOUT_S:g} s')
                try:
                    listed = client.call(ListParameters, f'/{name}/list_parameters',
                                         ListParameters.Request(depth=0), timeout=2.0)
                except TimeoutError:
                    pass
            names = list(listed.result.names)
            described = client.call(DescribeParameters, f'/{name}/describe_parameters',
                                    DescribeParameters.Request(names=names)).descriptors
            values = client.call(GetParameters, f'/{name}/get_parameters',
                                 GetParameters.Request(names=names)).values
            for descriptor, value in zip(described, values):
                if descriptor.name in BUILT_IN:
                    continue
                report.parameters.append(dict(
                    name=descriptor.name,
                    type=('any (dynamic typing)' if descriptor.dynamic_typing
                          else PARAMETER_TYPES.get(descriptor.type, str(descriptor.type))),
                    default=format_value(parameter_value_to_python(value)), range=format_range(descriptor),
                    read_only=descriptor.read_only,
                    description=' '.join(filter(None, (descriptor.description,
                                                       descriptor.additional_constraints)))))
            graph, since = _graph(client, name), time.monotonic()
            while time.monotonic() - since < GRAPH_SETTLE_S:
                client.spin_once(0.1)
                now = _graph(client, name)
                if now != graph:
                    graph, since = now, time.monotonic()
            report.interfaces = graph
    finally:
        node.stop()
    return report


def _interfaces_table(report: NodeReport) -> List[str]:
    notes = dict(NOTES.get(report.name, {}))
    rows = []
    for kind in ('publishes', 'subscribes', 'service', 'client'):
        for topic, types, latched in report.interfaces.get(kind, []):
            note = notes.pop(topic, '')
            note = '; '.join(filter(None, ['latched' if latched else '', note]))
            rows.append(f'| {kind} | `{topic}` | {types} | {_cell(note)} |')
    if notes:
        raise RuntimeError(f'docgen.NOTES of {report.name} name interfaces it does not have: '
                           f'{", ".join(sorted(notes))}')
    if not rows:
        return []
    return ['| | name | type | |', '|---|---|---|---|', *rows, '']


def _parameters_table(report: NodeReport) -> List[str]:
    lines = ['| parameter | type | default | range | read-only | description |',
             '|---|---|---|---|---|---|']
    for p in report.parameters:
        lines.append(f'| `{p["name"]}` | {p["type"]} | `{_cell(p["default"])}` | {_cell(p["range"])} | '
                     f'{"yes" if p["read_only"] else ""} | {_cell(p["description"])} |')
    return lines + ['']


def render(reports: Sequence[NodeReport]) -> str:
    """Return docs/nodes.md for the given node reports."""
    lines = [INTRO.format(built_in=' and '.join(f'`{name}`' for name in BUILT_IN)), '## Contents', '']
    lines += [f'- [{r.name}](#{r.name})' for r in reports] + ['']
    for report in reports:
        lines += [f'## {report.name}', '']
        for text in docstrings(report.name):
            lines += [text, '']
        lines += [f'`ros2 run aco_crawl {report.name}`; more in {SEE_ALSO[report.name]}.', '']
        lines += _interfaces_table(report)
        lines += _parameters_table(report)
    return '\n'.join(lines).rstrip('\n') + '\n'


def generate(domain_id: Optional[int] = None, nodes: Sequence[str] = NODES) -> str:
    """Start every node in turn and return docs/nodes.md's text."""
    with tempfile.TemporaryDirectory(prefix='aco_crawl_docgen_') as tmp:
        env = ros_env(domain_id)
        domain = int(env['ROS_DOMAIN_ID'])
        reports = []
        for name in nodes:
            run_dir = Path(tmp) / name
            run_dir.mkdir()
            reports.append(ask(name, domain, run_dir))
    return render(reports)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m aco_crawl.docgen', description=__doc__.splitlines()[0])
    parser.add_argument('--out', type=Path, default=NODES_MD, help='the file to write (default docs/nodes.md)')
    parser.add_argument('--check', action='store_true', help='write nothing; exit 1 if the file is stale')
    parser.add_argument('--domain', type=int, help='ROS domain of the nodes (default: ROS_DOMAIN_ID or a '
                        'private one)')
    args = parser.parse_args(argv)
    try:
        text = generate(args.domain)
    except RuntimeError as error:
        print(f'docgen: error: {error}', file=sys.stderr)
        return 2
    old = args.out.read_text() if args.out.is_file() else ''
    if args.check:
        if old == text:
            return 0
        sys.stdout.writelines(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                                   str(args.out), 'the nodes now'))
        print(f'{args.out} is stale: run make docs', file=sys.stderr)
        return 1
    args.out.write_text(text)
    print(f'wrote {args.out}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
