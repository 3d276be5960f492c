# Parameters of every aco_crawl node, loadable with
#   ros2 run aco_crawl <node> --ros-args --params-file config/params.yaml
# Each node reads its own section; `/**` sections apply to all nodes.
# Constants from the thesis or from measurement say where they come from.

# --- grid_publisher -------------------------------------------------------
grid_publisher:
  ros__parameters:
    map: board8            # text map or map_server YAML path, or a board name in config/boards
    resolution: 1.0        # m per cell of a text map (YAML maps bring their own)
    frame_id: map
    scenario: ""           # scenario YAML with timed obstacle events, "" for none
    repeatable: false      # true: scenario events at /odom stamps, answered on grid_ack (CrossingRun(repeatable=True) sets it)

# --- aco_planner ----------------------------------------------------------
aco_planner:
  ros__parameters:
    preset: default        # 'thesis' turns every improvement off (thesis ch. 2 exactly)
    # thesis §2.4 / §2.6.4 values
    ants: 100
    generations: 100
    alpha: 2.0             # pheromone factor α, eq. (2.1)
    beta: 1.0              # heuristic factor β, eq. (2.1)
    q0: 0.5                # probability of the greedy choice, eq. (2.1)
    rho: 0.1               # evaporation ρ per generation
    tau0: 10.0             # initial pheromone τ0
    executions: 1          # independent executions, best kept (thesis §2.5)
    objective: steps       # 'steps' (thesis) or 'length' (diagonal counts √2)
    time_limit_s: 5.0      # a service must answer: planning time bound
    # improvements over the thesis (docs/planner.md)
    progress_heuristic: true
    dead_ends: true
    normalised_deposit: true
    max_min: true
    tau_min_ratio: 0.05
    ant_shortcut: true
    walk_limit: 2.0
    restart_after: 50
    optimise_path: true    # thesis Fig. 4.4 optimisations of the output path
    # move rules
    corner_rule: strict    # strict | seed (thesis Fig. 4.3)
    max_turn_deg: 90.0     # thesis Fig. 4.2: no squares behind
    seed: 0
    use_start_heading: true
    # a turn on the spot before the first move costs turn / spin_turn_rate_deg_s * crawl_speed_m_s metres
    spin_cost: true                # weigh it against the best path within the heading limit; false = the limit binds
    spin_turn_rate_deg_s: 15.0     # cpg_gait turn_full 0.25 rad/s turns 14-16 deg/s on the spot (measured)
    crawl_speed_m_s: 0.1           # cpg_gait speed_full, ~0.1 m/s (measured)
    lethal_threshold: 65
    unknown_is_obstacle: true

# --- simulator ------------------------------------------------------------
simulator:
  ros__parameters:
    time_step: 0.0041666666666667   # 1/240 s: about 6x real time alone on a 2-core machine (measured)
    state_rate: 40.0                # Hz (simulated): /joint_states, /odom, /load/*, /clock; the gait answers each.
                                    # 40 Hz: RTF 4.3 over DDS vs 3.7 at 60 Hz, same gait figures (measured)
    real_time_factor: 1.0           # 0 = as fast as possible
    lockstep: false                 # true: wait for the gait's answer to every state (deterministic)
    pipeline: false                 # in lockstep, step from each state with the answer to the one before (crossings: true)
    lockstep_timeout: 2.0           # wall s; 0 = wait for ever
    lockstep_barriers: ""           # in lockstep, also wait for these nodes' answers (repeatable crossings: steering_ack,grid_ack,crossing_ack)
    wait_for_subscribers: 0         # hold the first step until /odom has this many subscribers
    publish_clock: true             # false: another source owns /clock; several robots: -r /clock:=/<robot>/clock
    gui: false
    start_x: 0.0
    start_y: 0.0
    start_heading: 0.0
    start_at_map_start: true
    default_board: board8           # config/boards/board8.txt until /map arrives; 'none' = empty floor
    lethal_threshold: 65
    max_map_cells: 40000            # a larger /map is refused: 2000x2000 cells took minutes and GBs to build (issue 10)
    friction: 0.8                   # lateral friction; PyBullet's default 0.5 lets the hands slip (measured)
    load_filter_tau: 0.03           # s; contact forces have single-step spikes over 1 kN (measured)
    load_spike_cap: 400.0           # N, raw contact force clipped before the filter (about 1.2x body weight)
    position_gain: 0.1              # at a 1/240 s step, rescaled with the step; 0.3 fights the floor: stance slips, motors at their caps (bench_crawl)
    rough_floor_m: 0.0              # m, bumps of a heightfield floor (sim.terrain, 16 m square); 0 = the flat ground plane
    floor_seed: 0                   # random seed of the bumps
    ground_truth: true              # World.truth: contacts, slip, loads, torque caps, clipping, power every physics step
    push_duration: 0.2              # simulated s a force received on /push acts on the trunk
    diagnostics_period: 1.0         # simulated s between ground-truth reports on /diagnostics (the ROS convention: ~1 Hz); 0 = none
    record_gif: ''
    record_fps: 8.0
    record_width: 320
    record_height: 240
    record_speed: 1.0
    record_view: follow

# --- cpg_gait -------------------------------------------------------------
cpg_gait:
  ros__parameters:
    cmd_vel_timeout: 1.0            # s of the node clock: no /cmd_vel for this long stops the gait (ROS controllers: 0.5; CrawlRun re-sends every 0.5 wall s); 0 = never
    sync_inputs: true               # exact-time sync of /joint_states with /odom and /load/* (DDS orders no topics)
    repeatable: false               # true: each /cmd_vel applied at the state after steering's answer (repeatable crossings)
    gait: trot                      # couplings of Righetti & Ijspeert (thesis Fig. 3.1); RobotCub demo uses trot
    arm_amplitude: 0.15             # rad, sqrt(m) of shoulder pitch (search of 150 gaits against the ground truth, docs/crawl.md)
    leg_amplitude: 0.262            # rad, sqrt(m) of hip pitch (same search)
    omega_stance: 3.1               # rad/s: stance pi/3.1 = 1.01 s (same search; 0.6 Hz, in the iCub demo's 0.3-1.5 Hz)
    omega_swing: 4.9                # rad/s: swing pi/4.9 = 0.64 s (same search; duty factor 0.61)
    alpha: 50.0                     # eq. 3.4-3.5; large because x is in rad (m ~ 0.09): 2*alpha*m ~ 9 /s
    f: 100.0                        # eq. 3.6 sigmoid steepness (Righetti & Ijspeert use a steep switch)
    coupling: 1.0                   # k_ij = +-1 (Righetti & Ijspeert; RobotCub demo trot matrix)
    b: 5.0                          # eq. 3.3, RobotCub crawling demo b = 5
    d: 10.0                         # eq. 3.1
    speed_full: 0.1                 # m/s of /cmd_vel linear.x at full amplitude (the trot's measured ~0.09 m/s)
    turn_full: 0.25                 # rad/s of /cmd_vel angular.z for the full turn: about its own yaw rate (15-16 deg/s, bench_crawl)
    turn_drive: 1.0                 # amplitude scale when turning on the spot (0.6 turns 2-3x slower, measured)
    min_drive: 0.05
    torso_yaw_sign: 1.0             # sign of torso_yaw for a left turn; idle while turn_max_yaw is 0 (see below)
    torso_roll_sign: -1.0           # -1: the torso roll helps a left turn on this posture (+1 works against it, measured)
    elbow_lift: 0.55                # rad at mid-swing: lifts the hand (0.3-0.4 land it early: hand slip 0.035 m/s, measured)
    knee_lift: -0.09                # rad at mid-swing (same search)
    hip_roll_lift: 0.03             # rad at mid-swing (same search)
    wrist_levelling: 1.0            # icub.WRIST_LEVELLING: palms stay level as the arms sweep (0: the wrists ride their 5 N m cap)
    turn_sweep_arm: 0.9             # shoulder roll per rad of the arm unit at a full turn: the hands follow the rotation (search of ~60 turning trials)
    turn_sweep_leg: 0.05            # hip roll per rad of the leg unit at a full turn: the knees barely sweep (same search)
    turn_sweep_rate: 0.5            # per s: the sweep follows the turn command this fast (an instant reversal rolled the robot over in a crossing)
    heading_gain: 1.0               # heading hold while straight, by amplitude factors (the torso yaw fought the crawl, measured)
    heading_max: 0.15               # largest factor difference for the heading hold
    load_feedback: true             # thesis 3.1 u_i (Righetti & Ijspeert), hand and knee loads; effect in bench_crawl
    feedback_F: 4.0
    contact_n: 20.0                 # N; static loads: ~37 N per hand, ~125 N per shank (measured)
    unload_n: 10.0
    support_n: 150.0
    phase_edge: 0.15
    max_hold_s: 0.15
    turn_yaw_step: 0.05             # thesis 3.2
    turn_roll_step: 0.012           # thesis 3.2
    turn_factor_step: 0.15          # per crawl step towards the factor targets (thesis 0.025: a turn would take 20 cycles)
    turn_max_yaw: 0.0               # thesis 0.43; torso yaw cuts the turn on the spot from 8 to 2 deg/s here (measured)
    turn_max_roll: 0.03             # thesis 0.103 (0.43 / 0.05 * 0.012); small for the slow turn (0 turns alike, measured)
    turn_outer_max: 0.85            # outer limbs' amplitude factor at a full turn while crawling (1.0: a 90 deg turn needs a 0.54 m circle)
    turn_inner_min: 0.1             # inner limbs' factor at a full turn while crawling (< 0 steps backwards)
    turn_outer_max_spin: 0.35       # outer limbs' factor at a full turn on the spot: small, the lateral sweep does the most
    turn_inner_min_spin: -0.25      # inner limbs' factor at a full turn on the spot (< 0: they step backwards)

# --- recorder -------------------------------------------------------------
recorder:
  ros__parameters:
    output: ""                      # bag directory to create; "" = bag_<date> in the current directory
    topics: []                      # [] = every topic, also those that appear while recording
    exclude: []                     # topics never recorded
    discovery_period: 1.0           # s between looks for new topics (steady clock)
    take_period: 0.02               # s (wall) between two takes of every message that came, in the order of reception

# --- steering -------------------------------------------------------------
steering:
  ros__parameters:
    goal_x: .nan                    # m, map frame, with goal_y (one alone is refused); NaN = no goal until one comes on goal_pose (RViz "2D Goal Pose")
    goal_y: .nan
    goal_tolerance: 0.0             # m: a goal on an obstacle moves to the nearest free cell within it; 0 = refused
    replan_every_cells: 5           # thesis 4.3: "recomputation ... for instance after every 5 steps"; 0 = never
    control_rate: 10.0              # Hz of the node clock (simulated under use_sim_time)
    repeatable: false               # true: control on /odom stamps, the policy on simulated time, answered on steering_ack
    map_barrier: false              # repeatable: each control step waits for grid_ack (every earlier /map out)
    plan_timeout_s: 10.0            # wall s for a /plan answer (the planner's own bound is 5 s)
    spin_fallback: false            # true: an empty answer is asked again with any first move (aco_planner's spin_cost already weighs the turn on the spot)
    corner_rule: strict             # as aco_planner's
    max_turn_deg: 90.0              # as aco_planner's
    lethal_threshold: 65
    forward_speed: 0.1              # m/s, cpg_gait speed_full: the full crawl (~0.1 m/s measured)
    max_turn: 0.25                  # rad/s, cpg_gait turn_full: ~16 deg/s (measured)
    heading_gain: 2.0               # rad/s per rad of heading error while crawling
    turn_min: 0.1                   # rad/s: ~5 deg/s while crawling, 0.05 hardly 1 deg/s (measured)
    deadband_deg: 3.0
    spin_deg: 35.0                  # heading error above which it turns on the spot
    resume_deg: 12.0                # ... until the error is below this
    lookahead: 0.6                  # cells ahead on the current segment (the carrot never rounds a corner)
    corner_cells: 0.2               # cells from a segment's end at which the next segment is taken
    goal_margin: 0.15               # cells inside the goal cell for REACHED
    off_route_cells: 0.8            # cells from the rest of the path for off route (thesis Fig. 4.9)

# --- scene_publisher --------------------------------------------------------
scene_publisher:
  ros__parameters:
    rate: 10.0                      # Hz of wall time: the links' poses from the newest /joint_states and /odom
    links: auto                     # tf (needs tf2_msgs), markers (mesh markers on /robot_markers), auto: tf if importable
    trail_spacing: 0.02             # m between the trunk trail's points
    trail_points: 5000              # most points the trail keeps

# --- foxglove_server --------------------------------------------------------
foxglove_server:
  ros__parameters:
    host: 127.0.0.1                 # this machine only; 0.0.0.0 serves every interface
    port: 8765                      # Foxglove's usual port; 0 = any free port (logged)
    topics: []                      # [] = every topic, also those that appear later
    exclude: []                     # topics never served
    discovery_period: 1.0           # s between looks for new topics (steady clock)
    message_backlog: 1024           # messages queued per client; a slower client loses the oldest
    stream_rate_hz: 20.0            # each stream (/odom, /joint_states, the loads, /tf ...) at most 20 a wall s, its newest; 0 = every message
    follow_start: true              # the odometry only once the simulation runs: a viewer never holds its start
