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
    # improvements over the thesis (see README, "ACO planner")
    dead_ends: true
    normalised_deposit: true
    max_min: true
    tau_min_ratio: 0.05
    ant_shortcut: true
    restart_after: 25
    optimise_path: true    # thesis Fig. 4.4 optimisations of the output path
    # move rules
    corner_rule: strict    # strict | seed (thesis Fig. 4.3)
    max_turn_deg: 90.0     # thesis Fig. 4.2: no squares behind
    seed: 0
    use_start_heading: true
    lethal_threshold: 65
    unknown_is_obstacle: true

# --- simulator ------------------------------------------------------------
simulator:
  ros__parameters: {}

# --- cpg_gait -------------------------------------------------------------
cpg_gait:
  ros__parameters: {}
