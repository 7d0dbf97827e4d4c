# Parameters of the four nodes of the Maneuver Interruption graph (standard ROS 2 format).
#
# Used by `mi launch` (the project's process launcher, pip environment) and by
# `ros2 launch mi_bringup graph.launch.py` (full ROS 2 install); both start each node with
# `--ros-args --params-file graph.yaml -r __node:=<section name>`. The section names are the
# node names of mi_bringup/graph_nodes.py. Values are the nodes' defaults; floats are written
# with a decimal point (a ROS parameter keeps the type it was declared with).
# Override one value for a run: `mi launch --set fdm.rate_hz=50.0`.
# Frames: core NED/FRD, topics ENU/FLU (see README "Frames and units").

mi_fdm:
  ros__parameters:
    use_sim_time: false           # the FDM is the clock source (/clock); it runs on wall time
    rate_hz: 100.0                # [Hz] integration rate (dt = 1 / rate_hz)
    backend: mi_fdm               # engine: 'mi_fdm' (our RK4) or 'jsbsim' (JSBSim flies the Drift)
    jsbsim_aircraft: ''           # jsbsim: JSBSim aircraft XML file ('' = the exported Drift)
    pacing: realtime              # 'realtime' (wall timer) or 'lockstep' (step on each command)
    lockstep_timeout: 0.5         # [s] wall time to wait for the answering command (lockstep)
    lockstep_acks: []             # lockstep: also wait for these nodes' LockstepAck (names)
    decision_period: 0.1          # [s] sim: states stamped at its multiples also go out on
                                  # /aircraft/decision_state; lockstep acks only on those
    wait_for_subscribers: 0       # lockstep: hold state 0 until this many subscriptions take it
                                  # (/aircraft/state and /aircraft/decision_state together)
    wait_for_recorders: 0         # lockstep: and this many take each of /aircraft/odom, /tf
                                  # and /clock (bag recorders: the pose goes out only when
                                  # subscribed, and a recorder matches each topic on its own)
    aircraft_marker_scale: 1.0    # size of /aircraft/marker (the Drift in base_link) [x true]
    initial_airspeed: 22.0        # [m/s] start in level trim at this airspeed
    initial_altitude: 100.0       # [m] above the ground
    initial_north: 0.0            # [m] start position, world NED x
    initial_east: 0.0             # [m] start position, world NED y
    initial_heading: 0.0          # [rad] clockwise from north
    max_steps: 0                  # stop integrating after this many steps (0 = never)
    frame_id: map                 # world frame of /aircraft/state and /aircraft/odom (ENU)
    child_frame_id: base_link     # body frame (FLU)
    publish_clock: true           # publish the simulation time on /clock
    clock_period: 10              # [steps] /clock on every N-th step (10 Hz sim at 100 Hz)
    warn_period: 2.0              # [s] wall, least spacing of repeated warnings
    flightgear_enabled: false     # stream the state to FlightGear (native-FDM UDP, version 24)
    flightgear_host: 127.0.0.1    # FlightGear's host; a non-loopback host is logged as such
    flightgear_port: 5550         # [UDP port] fgfs --native-fdm=socket,in,30,,5550,udp
    flightgear_rate_hz: 30.0      # [Hz] of simulation time, packets sent to FlightGear
    command_timeout: 0.5          # [s] sim without a command before the failsafe (README)
    failsafe_hold: 1.0            # [s] sim the failsafe holds the last command, then safe trim
    checkpoint: ''                # checkpoint file of the flight ('' = none; README "Reliability")
    checkpoint_period: 1          # [steps] between checkpoints (1 = every state)
    resume: false                 # continue the flight of an existing checkpoint
    wind: [0.0, 0.0, 0.0]         # [m/s] steady wind, ENU (where the air moves to); mi_fdm.air
    turbulence: none              # Dryden (MIL-F-8785C): none, light, moderate, severe
    air_seed: 0                   # seed of the turbulence stream (the harness's for a seed)
    mismatch_seed: -1             # >= 0: fly the Drift perturbed by this seed (-1: nominal)

mi_sensor_node:
  ros__parameters:
    use_sim_time: true            # stamps and the marker period follow the FDM's /clock
    field_file: ''                # obstacle field YAML (mi sensor field ...); '' = generate
    field_seed: 0                 # seed of the generated field when field_file is ''
    frame_id: map                 # frame of /obstacles and /obstacles/markers (ENU)
    marker_period: 0.5            # [s] least interval of marker updates without news
    show_unknown: true            # also draw the obstacles not seen yet (faded)
    step_period: 0.1              # [s] sim time between sensings (the planner's decision period)
    lockstep_ack: false           # answer each decision state on /lockstep/ack (lockstep pacing)
    warn_period: 5.0              # [s] wall, least spacing of repeated warnings
    sensing_range: 100.0          # [m] horizontal detection radius (paper Sec. IV.A.2)
    wall_growth_step: 1.0         # [m] least growth of a partly seen wall that counts as news
    # Generated field (used when field_file is ''); the paper's counts and sizes.
    length: 750.0                 # [m] start line x = 0 to goal line x = length
    width: 400.0                  # [m] corridor y in [-width/2, width/2]
    start_altitude: 50.0          # [m] above ground at the start
    circle_count: 3
    circle_radius_min: 30.0       # [m]
    circle_radius_max: 100.0      # [m]
    segment_count: 4
    segment_length_min: 60.0      # [m]
    segment_length_max: 200.0     # [m]
    start_clearance: 100.0        # [m] least distance from the start to any obstacle
    max_draws: 1000               # draws per obstacle before giving up

# The planner flies the `reported` flight profile (mi_planner.profile: the settings of the
# Sec. IV.D tables); `mi run --profile NAME` sets another. The controller refuses plans of
# another primitive library than its library_file: keep the two the same.
mi_planner:
  ros__parameters:
    use_sim_time: true
    library_file: package://mi_planner/data/library.npz  # a path, or a file of a package
    connections_file: ''          # connection library; '' = the full one `make setup` builds
    start_trim: level_v22         # trim of the first plan
    frame_id: map                 # frame of /plan, /plan/path, /plan/markers, /interruptions
    warn_period: 2.0              # [s] wall, least spacing of repeated warnings
    lockstep_ack: false           # answer each decision state on /lockstep/ack (lockstep pacing)
    sensor_node: ''               # lockstep: decide on a state with this node's map of it
    clock_tick: 0.0               # [s] per call: budgets on a counting clock (0 = wall clock)
    step_period: 0.1              # [s] sim time between Algorithm 1 steps (decision period)
    field_length: 750.0           # [m] goal line at x north = field_length
    field_width: 400.0            # [m] corridor |y east| <= field_width / 2
    wind: [0.0, 0.0, 0.0]         # [m/s] steady wind, ENU, known to the planner (mi_planner.plan)
    # Algorithm 1 (ReplannerSettings)
    interruption: true            # false: the baseline Maneuver Automaton
    t_h: 1.0                      # [s] least time between switches
    bumper: 10.0                  # [m] obstacle inflation for tracking errors
    priority: earliest            # connection order: 'earliest' switch or least 't_ab'
    horizon: 250.0                # [m] plan to x + horizon
    replan_distance: 150.0        # [m] extend when the plan ends closer than this ahead
    max_connections: 400          # connections popped per decision at most
    decision_budget: 0.08         # [s] wall time of one decision's searches
    retry_interval: 0.5           # [s] wait before retrying a failed re-plan, same obstacles
    altitude_min: 20.0            # [m] above the ground
    altitude_max: 150.0           # [m] above the ground
    trigger: extended             # 'extended' or the paper's 'literal' Algorithm 1 trigger
    replan_from: flown            # re-plan from the 'flown' state or the 'reference'
    anchor: library               # a flown re-plan anchors in the whole 'library' or the 'segment'
    deviation_replan: 10.0        # [m] flown: also re-plan when this far off the plan (0: never)
    widen_band_to_flown: false    # flown: plan from outside the altitude band, no farther out
    # Hybrid A* (SearchSettings)
    cell_xy: 5.0                  # [m] grid cell in x and y
    cell_z: 10.0                  # [m] grid cell in z
    heading_bins: 24              # 15 deg bins
    coast_times: [1.0, 2.0, 4.0]  # [s] trim-hold edges
    heuristic_weight: 2.0         # > 1: weighted A* (cost at most this times optimal)
    centreline_weight: 0.5        # extra cost per second at the corridor edge
    maneuver_penalty: 0.2         # [s] per maneuver edge
    max_expansions: 3000
    time_budget: 0.05             # [s] wall time of one search

mi_controller:
  ros__parameters:
    use_sim_time: true
    library_file: package://mi_planner/data/library.npz  # plans must be of it ('' = any)
    hold_airspeed: 22.0           # [m/s] level flight flown until the first plan
    frame_id: map
    warn_period: 2.0              # [s] wall, least spacing of repeated warnings
    planner_node: ''              # lockstep: answer decision states after its plan ('' = no)
    step_period: 0.1              # [s] sim time between the planner's decisions
    # Primitive tracker (mi_controller.controller.ControllerSettings: the laws and why these
    # numbers); `mi run --controller moving-air` sets its tuning for turbulence and a wrong
    # model (docs/results/robustness/development/controller.md).
    sample_period: 0.01           # [s] time between commands (the FDM step)
    gain_roll: 6.0                # [1/s] eq. 2 diagonal gains
    gain_pitch: 4.0               # [1/s]
    gain_heading: 3.0             # [1/s]
    gain_speed: 1.0               # [1/s]
    l1_period: 10.0               # [s] L1 guidance
    l1_damping: 0.75
    l1_min: 10.0                  # [m] floor for low groundspeeds
    l1_max: 95.0                  # [m] inside the 100 m sensing radius
    max_roll_correction: 0.7854   # [rad] 45 deg
    max_pitch_rate_correction: 0.5  # [rad/s]
    max_heading_aim: 0.7854       # [rad] 45 deg
    max_climb_aim: 0.3491         # [rad] 20 deg
    position_feedback: true       # false: pure eq. 2 on the reference states
    blend_low: 1.0                # [m] L1's blend weight is 0 below ...
    blend_high: 10.0              # [m] ... and 1 above
    path_window: 5.0              # [s] closest-point search around the plan time
    along_track_gain: 0.2         # [1/s] speed target per metre behind the reference
    max_speed_correction: 3.0     # [m/s]
    energy_pitch_fraction: 0.0    # of the speed rate a saturated throttle cannot give, as a climb
    pitch_rate_kp: 0.1            # [rad elevator per rad/s] inner loop
    pitch_rate_ki: 0.3            # [rad elevator per rad]
    roll_rate_kp: 0.05            # [rad aileron per rad/s]
    roll_rate_ki: 0.2             # [rad aileron per rad]
    yaw_rate_kp: 0.2              # [rad rudder per rad/s]
    yaw_rate_ki: 0.2              # [rad rudder per rad]
    sideslip_gain: 5.0            # [1/s] yaw rate asked per rad of sideslip
    throttle_kp: 0.34             # [1 per m/s^2]
    throttle_ki: 0.1              # [1 per m/s]
    surface_limit: 0.4363         # [rad] ControlSurfaces.msg limits
    throttle_min: 0.0
    throttle_max: 1.0
