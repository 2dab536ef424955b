# carbot's configuration: one car. Every setting is here with its default and
# what it does; delete what you do not change. Check a file with
#   carbot config check /etc/carbot/carbot.yaml
# Units: metres, seconds, radians (DESIGN.md 1); pulse widths in µs.
car: "car1"  # this car's name, in logs and telemetry keys (default: the hostname)
# the RPLiDAR
lidar:
  port: "/dev/ttyUSB0"  # serial port of the lidar's USB adapter
  baudrate: 115200  # the A1M8 talks at 115200 baud
  mount_yaw: 0.0  # angle (rad, CCW) from the car's forward axis to the lidar's 0° mark
  range_min: 0.15  # closest distance (m) the device measures; nearer is dropped
  range_max: 12.0  # farthest distance (m) the device measures; farther is dropped
  near_range: 1.5  # below this distance (m) the noise is near_noise
  near_noise: 0.0005  # standard deviation of a distance below near_range (m)
  far_noise: 0.01  # standard deviation beyond near_range, as a fraction of the distance
  read_timeout_s: 0.5  # a read that gets no bytes for this long is a stall
  start_timeout_s: 3.0  # time after a start for the first complete revolution (motor spin-up)
  stall_s: 1.0  # no complete revolution for this long while reading is a stall
  lost_s: 0.45  # no good scan for this long: state 'lost' (above one scan period)
  backoff_min_s: 0.05  # wait before the second reconnect in a row; doubles
  backoff_max_s: 1.0  # longest wait between reconnects
  reset_wait_s: 2.0  # wait after a RESET while the core reboots
  min_samples: 100  # fewest samples in a revolution (2000/s at 10 Hz is 200)
  max_gap_deg: 10.0  # widest angle between consecutive samples, round to the next revolution's first (the device sends every sample, no-returns too)
  backlog_bytes: 4000  # unread bytes beyond this mean we fell behind: resync
# steering servo and ESC through pigpiod
drive:
  host: null  # pigpiod host (default: PIGPIO_ADDR, else localhost)
  port: null  # pigpiod port (default: PIGPIO_PORT, else 8888)
  # steering servo
  steering:
    gpio: 17  # Broadcom GPIO of the steering servo
    centre_us: 1500  # pulse for straight ahead
    left_us: 1900  # pulse at +max_angle (full left)
    right_us: 1100  # pulse at -max_angle (full right)
    max_angle: 0.35  # steering angle (rad) at the left/right pulses
    slew_us_per_s: 4000.0  # fastest change of the steering pulse
  # ESC
  throttle:
    gpio: 18  # Broadcom GPIO of the ESC
    neutral_us: 1500  # ESC neutral (motor off)
    forward_max_us: 1700  # the most forward pulse carbot may send
    reverse_max_us: 1300  # the most reverse pulse carbot may send (also the brake of a double tap)
    speed_table: [[1600, 0.5], [1700, 1.0], [1400, -0.5]]  # measured [pulse_us, speed m/s] points, at least two, one of them forward, speeds at most 5 m/s either way; (neutral_us, 0) is implied; linear between points
    reverse: "double_tap"  # reverse: never; straight away; or after brake-neutral (ESCs in forward/brake/reverse mode, most hobby ESCs' default; on a forward/brake ESC the tap only brakes)
    slew_us_per_s: 2000.0  # fastest change of the throttle pulse away from neutral
    arm_s: 2.0  # neutral held on start so that the ESC arms
    brake_s: 0.2  # double tap: how long the first reverse pulse (brake) lasts
    tap_neutral_s: 0.2  # double tap: neutral between brake and reverse
  deadman_s: 0.25  # pigpiod puts the throttle to neutral if carbot is silent this long
  tick_s: 0.01  # the motion script's tick (MILS): how late past its deadline it may go neutral
  refresh_s: 0.05  # how often a running step refreshes the deadman and slews
  call_timeout_s: 0.25  # longest wait for one pigpiod reply
  connect_timeout_s: 1.0  # longest wait to connect to pigpiod
  off_after_neutral_s: 0.05  # on close: neutral held this long before pulses go off
  reconnect_min_s: 0.2  # first wait before reconnecting to a lost pigpiod
  reconnect_max_s: 5.0  # longest wait between reconnection attempts
  restart_frozen: [systemctl, --no-block, --no-ask-password, restart, pigpiod.service]  # run when pigpiod stops answering: its exit stops the pulses it left on (docs/drive.md); [] for none
# the room, column and cars
perception:
  car_length: 0.45  # outline of a car along its forward axis (m)
  car_width: 0.3  # outline of a car across (m)
  column_size: 0.3  # side of the square reference column (m)
  column_from_north: 0.5  # the column's centre from the north wall (m)
  column_from_east: 0.5  # the column's centre from the east wall (m)
  # the lidar's range, noise and mounting: perception takes them from lidar: above
  min_points: 20  # fewer valid returns than this: too_few_points
  min_car_points: 3  # fewest returns that make a car
  neighbour_range: 8.0  # cars farther than this (m) are not reported
  wall_min_points: 5  # fewest returns that make a wall
  column_min_points: 3  # fewest returns that make the column
# the car's geometry (max_speed and time_constant: dry runs only)
vehicle:
  wheelbase: 0.26  # distance between the axles (m)
  rear_axle: 0.13  # distance from the body's centre back to the rear axle (m)
  max_steering: 0.35  # steering limit (rad), either way
  max_speed: 1.5  # speed at full throttle (m/s)
  time_constant: 0.25  # first-order lag of the speed behind the throttle (s)
# the formation to take
formation:
  file: "square4"  # a shipped formation's name (square4, t5, wedge7, ...), or a YAML file's path
  sensing_radius: null  # targets see only places this close (m); null: all
# the formation algorithm (paper sections 2-3)
params:
  kernel: "convolved"  # peak width law: paper kappa = beta r^2 + tau; convolved 1/kappa = 1/(beta r^2) + tau
  alpha: 2.0  # peak height of a neighbour beyond r_s
  beta: 0.1  # how fast peaks narrow with distance (1/m^2)
  tau: 0.1  # minimum peak width term
  r_s: 0.5  # safe distance (m): closer neighbours weigh r/(r - r_d)
  r_d: 0.25  # danger distance (m): no move may bring a neighbour this close
  bins: 360  # B: samples of the view over [0, 2 pi)
  candidates: 360  # K: candidate directions tried per step (the point simulator; a car tries arcs)
  speed: 1.0  # v: maximum speed (m/s) in the speed law (11)
  delta: 0.05  # delta: cost below which a place counts as reached
  step_time: 1.0  # T_s: time of one step (s)
  assignment: "joint"  # greedy: the paper's own least-cost target; joint: the whole assignment, solved by every agent
  turn_limit: 0.35  # double integrator: largest change of direction per step (rad; a car: its steering lock)
  accel_limit: 0.25  # double integrator: largest change of speed per step (m/s)
  line_search: true  # steepest-descent direction, and a step halved until the cost falls (false: the paper's rule)
  cohesion: true  # never step so that a neighbour ends up farther than the formation's reach
# the control loop
controller:
  mode: "stepwise"  # stepwise: scan at rest, plan, drive one step, stop (paper section 5); continuous: plan on every scan while moving
  settle_s: 0.3  # after a step, wait this long for the car to come to rest before scanning
  resume_factor: 2.0  # converged cars resume once their cost D exceeds resume_factor x delta
  max_step: 0.5  # longest step (m): the paper's cars moved in steps of a few decimetres
  min_step: 0.02  # steps shorter than this (m) are not driven
  give_way_after: [3, 15]  # a car blocked for a random number of plans in this range (min, max) gives way: it steps to where it leaves the nearest car most room
  step_speed: 0.5  # speed (m/s) a step is driven at; its length sets its time (at most 1.5, and at most what drive.throttle.speed_table reaches)
  warm_goal: false  # start the search for the goal at the last plan's goal while the cars seen stand still among themselves (a plan ~2x cheaper: docs/daemon.md)
# limits that outrank the algorithm
safety:
  body_gap: 0.25  # closest this car's body may come to another car's (m, outline to outline, the outline perception fits); each stays on its side of the line halfway across the gap
  wall_gap: 0.1  # closest the car's body may come to a wall (m)
  point_gap: 0.1  # closest the car's body may come to any lidar return (m): what perception took for no car (a missed car, a person, a box) is no less solid
  column_clearance: 0.55  # closest the car's centre may come to the column's centre (m)
  max_scan_age_s: 0.25  # while moving, no new scan for this long stops the car (lidar lost; at most 0.5: three scans of an A1 at 6.4 Hz)
  max_step_s: 2.0  # longest a single step may last
  retry_s: 0.5  # while holding on a fault, how often to try again (also how long a step may overrun before the car is stopped)
  column_hidden_s: 30.0  # with the column hidden (by another car, say), drive on the walls and the tracked heading for at most this long (s of driving: standing still, the heading cannot drift), then only by the corners seen empty, else hold
# publishing over Eclipse Zenoh, and commands (docs/telemetry.md)
telemetry:
  enabled: false  # publish telemetry over zenoh (off: no socket, no zenoh import)
  mode: "peer"  # peer: no router needed; client: through a router
  connect: []  # endpoints to connect to, e.g. tcp/192.168.1.20:7447
  listen: ["tcp/[::]:7447"]  # endpoints to listen on (peer mode)
  multicast: true  # multicast scouting: find peers on the LAN without endpoints
  queue: 256  # messages waiting to be sent; when full the oldest is dropped and counted
  # certificates for tls/ endpoints
  tls:
    root_ca: ""  # CA certificate that signed the peers' certificates
    cert: ""  # this node's certificate (presented when listening and, with mutual, connecting)
    key: ""  # this node's private key
    mutual: true  # require a certificate from peers that connect (mTLS)
  # zenoh user/password authentication
  auth:
    user: ""  # the name this node presents
    password: ""  # its password (or password_file)
    password_file: ""  # a file holding the password (first line), kept out of the config
    dictionary_file: ""  # the `user:password` lines this node accepts from its peers
  # e-stop, resume, parameters
  commands:
    enabled: false  # accept stop/resume/params commands (needs auth)
    max_bytes: 4096  # larger command payloads are refused unread
# `carbot run --dry-run`: the simulated room
dry_run:
  scene: "lab6x5_square"  # a shipped scene's name (lab6x5_square, ...), or a YAML file's path
  car: "a"  # which car of the scene this daemon drives; the others stand still
  seed: 0  # seed of the simulated lidar's noise
  realtime: true  # run at the speed of the clock (false: as fast as the CPU allows)
