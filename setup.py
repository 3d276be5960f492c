"""Build script of the aco_crawl ament_python package (colcon and pip)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'aco_crawl'

# Node executables: `ros2 run aco_crawl <name>` on a colcon build, and the
# same names on the PATH of the pip-installed venv.
NODES = {
    'grid_publisher': 'aco_crawl.nodes.grid_publisher:main',
    'aco_planner': 'aco_crawl.nodes.aco_planner:main',
    'cpg_gait': 'aco_crawl.nodes.cpg_gait:main',
    'simulator': 'aco_crawl.nodes.simulator:main',
    'steering': 'aco_crawl.nodes.steering:main',
    'recorder': 'aco_crawl.nodes.recorder:main',
    'scene_publisher': 'aco_crawl.nodes.scene_publisher:main',
    'foxglove_server': 'aco_crawl.nodes.foxglove_server:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.xml')),
        (f'share/{PACKAGE}/config/boards', glob('config/boards/*')),
        (f'share/{PACKAGE}/config/scenarios', glob('config/scenarios/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='aco_crawl developers',
    maintainer_email='aco-crawl@example.org',
    description='ACO path planning and CPG crawling for the iCub (ROS 2 Jazzy)',
    license='BSD-3-Clause',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in NODES.items()]
        + ['aco-crawl = aco_crawl.cli:main',
           # `ros2 run aco_crawl orchestrate ...`: the same as `aco-crawl demo ...`
           'orchestrate = aco_crawl.cli:orchestrate'],
    },
)
