"""The simulator node's parameters as one dataclass: names, defaults, ranges and descriptions (no ROS here).

Each field with a 'help' in its metadata is a ROS parameter of the `simulator`
node (ros_common.declare_fields reads 'help', 'min', 'max', 'read_only' and
'choices'); the descriptions are the parameters' documentation (docs/nodes.md).
:meth:`SimulatorParams.validate` holds the rules between fields. Only the
checks that need the machine (a display for ``gui``) stay in the node.
"""
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Tuple

from aco_crawl.planning.grid import LETHAL_THRESHOLD

#: The GIF's camera views (``record_view``).
RECORD_VIEWS = ('follow', 'board')


@dataclass
class SimulatorParams:
    """Everything the simulator reads at start-up; the metadata makes each field a ROS parameter."""

    time_step: float = field(default=1.0 / 240.0, metadata={
        'help': 'Physics step of PyBullet in simulated seconds (1/240 s, PyBullet\'s own default, by default).',
        'min': 1e-4, 'max': 0.02, 'read_only': True})
    state_rate: float = field(default=40.0, metadata={
        'help': 'Rate, in Hz of simulated time, of /joint_states, /odom, /load/* and /clock; the gait answers '
                'every /joint_states with one /joint_commands. It is rounded to a whole number of physics steps '
                'per state and must not exceed the physics rate 1/time_step.',
        'min': 1.0, 'max': 1000.0, 'read_only': True})
    real_time_factor: float = field(default=1.0, metadata={
        'help': 'Simulated seconds per wall second (1 = real time); 0 runs as fast as the machine allows.',
        'min': 0.0, 'max': 100.0})
    lockstep: bool = field(default=False, metadata={
        'help': 'When true, every physics step after a state waits for the joint command answering that state, '
                'so a run does not depend on the machine\'s speed (deterministic runs).',
        'read_only': True})
    pipeline: bool = field(default=False, metadata={
        'help': 'In lockstep, step from each state with the answer to the state before it (the first step '
                'with the answer to the initial state), so the gait computes the next answer while the physics '
                'steps: one state of control delay, as deterministic as plain lockstep, and faster on two '
                'cores. Needs lockstep.',
        'read_only': True})
    lockstep_timeout: float = field(default=2.0, metadata={
        'help': 'In lockstep, step on anyway after this many wall seconds without an answering joint command '
                '(warned once); 0 waits for ever.',
        'min': 0.0, 'max': 3600.0})
    lockstep_barriers: str = field(default='', metadata={
        'help': 'Repeatable crossings: topics (comma-separated, e.g. steering_ack,grid_ack) on which nodes '
                'besides the gait hold the simulation with sensor_msgs/TimeReference answers (header.stamp the '
                'state handled, time_ref the next state that node must answer): no state at or past a '
                'node\'s time_ref is stepped from until its next answer, and once the gait has answered a '
                'state none is re-sent. Needs lockstep. \'\' = the gait alone.',
        'read_only': True})
    wait_for_subscribers: int = field(default=0, metadata={
        'help': 'Hold the first physics step until /odom has this many subscribers (the gait, a recorder, a '
                'monitor), so nobody misses the start; 0 starts at once.',
        'min': 0, 'max': 100})
    publish_clock: bool = field(default=True, metadata={
        'help': 'Publish the simulated time on /clock at state_rate, for nodes under use_sim_time. Turn it off '
                'when another source owns /clock. With several simulators, give each robot\'s nodes their own '
                'clock with the remap -r /clock:=/<robot>/clock (the simulator publishes through the same '
                'remap) instead of two simulators on one /clock.',
        'read_only': True})
    gui: bool = field(default=False, metadata={
        'help': 'Open PyBullet\'s viewer window (needs a display: DISPLAY or WAYLAND_DISPLAY).',
        'read_only': True})
    start_x: float = field(default=0.0, metadata={
        'help': 'Start position x of the trunk in metres, map frame (unused when start_at_map_start finds a '
                'start cell).',
        'min': -1000.0, 'max': 1000.0})
    start_y: float = field(default=0.0, metadata={
        'help': 'Start position y of the trunk in metres, map frame (unused when start_at_map_start finds a '
                'start cell).',
        'min': -1000.0, 'max': 1000.0})
    start_heading: float = field(default=0.0, metadata={
        'help': 'Start heading in radians, map frame: 0 faces +x (east), counter-clockwise positive.',
        'min': -7.0, 'max': 7.0})
    start_at_map_start: bool = field(default=True, metadata={
        'help': 'When the default board has a start cell S, start at its centre (instead of start_x, start_y).',
        'read_only': True})
    default_board: str = field(default='board8', metadata={
        'help': 'Board of config/boards (a name such as board8) built until the first /map arrives; \'none\' '
                'or \'\' is an empty floor.',
        'read_only': True})
    lethal_threshold: int = field(default=LETHAL_THRESHOLD, metadata={
        'help': 'OccupancyGrid value (1-100) from which a /map cell holds an obstacle box; unknown cells (-1) '
                'are obstacles.',
        'min': 1, 'max': 100})
    max_map_cells: int = field(default=40000, metadata={
        'help': 'Largest /map (width x height cells) the world is built for; a larger one is refused with a '
                'logged error (building 2000x2000 cells took minutes and gigabytes).',
        'min': 1, 'max': 10**8})
    friction: float = field(default=0.8, metadata={
        'help': 'Lateral (Coulomb) friction coefficient of the robot\'s links and of the floor.',
        'min': 0.05, 'max': 3.0, 'read_only': True})
    load_filter_tau: float = field(default=0.03, metadata={
        'help': 'Time constant in seconds of the first-order low-pass filter of the load sensors (/load/*); '
                '0 = unfiltered.',
        'min': 0.0, 'max': 1.0, 'read_only': True})
    load_spike_cap: float = field(default=400.0, metadata={
        'help': 'Raw contact force in newtons at which a load sensor is clipped before its filter: '
                'single-step contact spikes exceed 1 kN.',
        'min': 1.0, 'max': 1e5, 'read_only': True})
    position_gain: float = field(default=0.1, metadata={
        'help': 'Position-control gain of the joint motors (the share of the error closed per step) at a '
                '1/240 s step, rescaled to time_step so the motors keep their time constant.',
        'min': 0.01, 'max': 1.0, 'read_only': True})
    rough_floor_m: float = field(default=0.0, metadata={
        'help': 'Height in metres of the random bumps of a rough heightfield floor (16 m square around the '
                'origin); 0 = the flat ground plane.',
        'min': 0.0, 'max': 0.1, 'read_only': True})
    floor_seed: int = field(default=0, metadata={
        'help': 'Random seed of the rough floor\'s bumps (the same seed gives the same floor).',
        'min': 0, 'max': 2**31 - 1, 'read_only': True})
    ground_truth: bool = field(default=True, metadata={
        'help': 'Measure the ground truth every physics step (support, slip, floor load, torque caps, '
                'clipping, stride, power) and publish it on /diagnostics.',
        'read_only': True})
    push_duration: float = field(default=0.2, metadata={
        'help': 'Simulated seconds a force received on /push acts on the trunk.',
        'min': 0.001, 'max': 10.0})
    diagnostics_period: float = field(default=1.0, metadata={
        'help': 'Publish the ground truth on /diagnostics every this many simulated seconds (about 1 Hz is the '
                'ROS convention); 0 = never.',
        'min': 0.0, 'max': 3600.0, 'read_only': True})
    record_gif: str = field(default='', metadata={
        'help': 'Write the run to this animated GIF when the node stops; its folder must exist and be '
                'writable. \'\' records nothing.',
        'read_only': True})
    record_fps: float = field(default=8.0, metadata={
        'help': 'Frames per simulated second recorded in the GIF (at most one per state).',
        'min': 0.5, 'max': 30.0, 'read_only': True})
    record_width: int = field(default=320, metadata={
        'help': 'Width of the GIF in pixels.', 'min': 64, 'max': 1920, 'read_only': True})
    record_height: int = field(default=240, metadata={
        'help': 'Height of the GIF in pixels.', 'min': 48, 'max': 1080, 'read_only': True})
    record_speed: float = field(default=1.0, metadata={
        'help': 'Playback speed of the GIF: 1 plays in simulated real time, 5 plays a 100 s run in 20 s.',
        'min': 0.1, 'max': 100.0, 'read_only': True})
    record_view: str = field(default='follow', metadata={
        'help': 'Camera of the GIF: \'follow\' (beside the robot, following it) or \'board\' (the whole board '
                'from above).',
        'choices': RECORD_VIEWS, 'read_only': True})

    @property
    def steps_per_state(self) -> int:
        """Physics steps between two states (state_rate rounded to whole steps)."""
        return max(1, int(round(1.0 / (self.state_rate * self.time_step))))

    @property
    def barrier_topics(self) -> Tuple[str, ...]:
        """Return the topics of ``lockstep_barriers``, in order."""
        return tuple(name.strip() for name in self.lockstep_barriers.split(',') if name.strip())

    def validate(self) -> None:
        """Raise ValueError (one line) when fields disagree with each other or with the file system."""
        if self.pipeline and not self.lockstep:
            raise ValueError('pipeline needs lockstep:=true')
        if self.barrier_topics and not self.lockstep:
            raise ValueError(f'lockstep_barriers ({self.lockstep_barriers!r}) needs lockstep:=true')
        for name in self.barrier_topics:
            if not all(c.isalnum() or c in '_/' for c in name) or name[0].isdigit():
                raise ValueError(f'lockstep_barriers: {name!r} is not a topic name')
        if self.record_view not in RECORD_VIEWS:
            raise ValueError(f"record_view must be 'follow' or 'board', not {self.record_view!r}")
        if self.state_rate * self.time_step > 1.0 + 1e-9:
            raise ValueError(f'state_rate ({self.state_rate:g} Hz) must not exceed the physics rate '
                             f'1/time_step ({1.0 / self.time_step:g} Hz)')
        if self.record_gif:
            folder = Path(self.record_gif).resolve().parent
            if not os.access(folder, os.W_OK):
                raise ValueError(f'record_gif: folder {str(folder)!r} does not exist or is not writable')

    def world_kwargs(self) -> Dict[str, Any]:
        """Return the keyword arguments of sim.world.World that these parameters set."""
        return dict(time_step=self.time_step, friction=self.friction, load_filter_tau=self.load_filter_tau,
                    load_spike_cap=self.load_spike_cap, position_gain=self.position_gain,
                    rough_floor_m=self.rough_floor_m, floor_seed=self.floor_seed, ground_truth=self.ground_truth)

    @property
    def floor(self) -> str:
        """Return the floor in words, for the start-up log."""
        if self.rough_floor_m > 0.0:
            return f'a rough floor (bumps ±{self.rough_floor_m:g} m, seed {self.floor_seed})'
        return 'a flat floor'
