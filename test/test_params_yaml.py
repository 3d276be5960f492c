"""config/params.yaml: loadable, and every node's section says what that node's declared defaults are."""
import math
from dataclasses import fields

import pytest
import yaml

from aco_crawl.locomotion.cpg import GaitParams, LoadFeedback
from aco_crawl.locomotion.turning import TurningSchema
from aco_crawl.nodes.aco_planner import NODE_DEFAULTS
from aco_crawl.paths import config_dir
from aco_crawl.planning.aco import AcoParams
from aco_crawl.ros_common import parameter_fields

PARAMS = yaml.safe_load((config_dir() / 'params.yaml').read_text())
NODES = ('grid_publisher', 'aco_planner', 'simulator', 'cpg_gait', 'steering', 'recorder', 'scene_publisher',
         'foxglove_server')
#: Parameters every rclpy node declares by itself.
BUILT_IN = {'use_sim_time', 'start_type_description_service'}


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True            # NaN = none (steering's goal_x, goal_y)
    if isinstance(a, float) or isinstance(b, float):
        return not isinstance(a, bool) and not isinstance(b, bool) and math.isclose(a, b, rel_tol=1e-9)
    return a == b and type(a) is type(b)


def test_every_section_is_a_ros_parameters_mapping():
    assert set(PARAMS) == set(NODES)
    for node, section in PARAMS.items():
        assert set(section) == {'ros__parameters'}, node
        assert isinstance(section['ros__parameters'], dict), node


def test_the_planner_section_repeats_the_aco_defaults():
    planner = PARAMS['aco_planner']['ros__parameters']
    defaults = AcoParams.from_preset('default', **NODE_DEFAULTS)
    for f in fields(AcoParams):
        assert planner[f.name] == getattr(defaults, f.name), f.name


@pytest.mark.parametrize('cls', [GaitParams, LoadFeedback, TurningSchema])
def test_the_gait_section_repeats_the_cores_defaults(cls):
    gait = PARAMS['cpg_gait']['ros__parameters']
    for name, f in parameter_fields(cls):
        assert same(gait[name], f.default), name


@pytest.fixture(scope='module')
def rclpy_default_context():
    import rclpy
    rclpy.init()
    yield
    rclpy.shutdown()


@pytest.mark.timeout(120)
@pytest.mark.parametrize('name', NODES)
def test_the_section_sets_exactly_what_the_node_declares_to_its_defaults(name, rclpy_default_context, monkeypatch):
    """Each node built once in this process (not spun): the parameters it declares, with their defaults."""
    import importlib
    module = importlib.import_module(f'aco_crawl.nodes.{name}')
    if name == 'foxglove_server':
        # Its default port is the machine's 8765, which a server of another test run may hold: the
        # declarations are what is read here, so the socket is not opened.
        monkeypatch.setattr(module.foxglove, 'start_server', lambda **kwargs: _Unbound(kwargs['port']))
    factory = {'grid_publisher': 'GridPublisher', 'aco_planner': 'AcoPlanner', 'simulator': 'Simulator',
               'cpg_gait': 'CpgGait', 'steering': 'Steering',
               'recorder': 'Recorder', 'scene_publisher': 'ScenePublisher',
               'foxglove_server': 'FoxgloveServer'}[name]
    node = getattr(module, factory)()
    try:
        declared = {n: p.value for n, p in node._parameters.items() if n not in BUILT_IN}
    finally:
        node.destroy_node()
    in_file = PARAMS[name]['ros__parameters']
    assert set(in_file) == set(declared)
    assert {n: (in_file[n], v) for n, v in declared.items() if not same(in_file[n], v)} == {}


class _Unbound:
    """What foxglove.start_server returns, for a server that never listened (its port, stop())."""

    def __init__(self, port: int):
        self.port = port

    def stop(self) -> None:
        pass
