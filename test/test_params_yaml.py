"""config/params.yaml: loadable, and the planner's section says what the code's defaults are."""
from dataclasses import fields

import yaml

from aco_crawl.nodes.aco_planner import NODE_DEFAULTS
from aco_crawl.paths import config_dir
from aco_crawl.planning.aco import AcoParams

PARAMS = yaml.safe_load((config_dir() / 'params.yaml').read_text())


def test_every_section_is_a_ros_parameters_mapping():
    for node, section in PARAMS.items():
        assert set(section) == {'ros__parameters'}, node
        assert isinstance(section['ros__parameters'], dict), node


def test_the_planner_section_repeats_the_aco_defaults_and_nothing_else_differs():
    planner = PARAMS['aco_planner']['ros__parameters']
    defaults = AcoParams.from_preset('default', **NODE_DEFAULTS)
    for f in fields(AcoParams):
        assert planner[f.name] == getattr(defaults, f.name), f.name
