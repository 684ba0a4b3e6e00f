# Every parameter of the live system at its default (node-name keyed, as --params-file expects).
#   ros2 run drillstring_vibration bringup --ros-args --params-file config/drillstring.yaml
#   python -m drillstring_analysis.ros.bringup --ros-args --params-file config/drillstring.yaml
# Units, ranges and which parameters are read-only at run time: `ros2 param describe`, or
# drillstring_sim/ros/sim_parameters.py, drillstring_analysis/ros/analysis_parameters.py and
# drillstring_analysis/ros/recorder_node.py.
# Read-only ones (the modal basis, the forecast worker, the recorder's) take effect at start only.
# bringup's own switch for the recorder: `--ros-args -p record:=false` (launch: `record:=false`).
drillstring_sim:
  ros__parameters:
    preset: thesis  # configuration the model fields default to: thesis or field (field: 2150 m field string, 3 torsional modes, 150 kN), read-only
    rpm: 45.0  # spindle speed the string is driven at [rpm]
    rpm_ramp_rate: 0.0  # rate the spindle follows a new rpm at (0 = a step) [rpm/s]
    real_time_factor: 1.0  # simulated seconds per wall-clock second
    sample_rate_hz: 200.0  # samples published per simulated second [Hz]
    tick_rate_hz: 50.0  # wall-clock timer rate advancing the simulation [Hz]
    collar_length: 23.0  # drill collar length between the stabilizers [m], read-only
    collar_outer_diameter: 0.2286  # drill collar outer diameter [m], read-only
    collar_inner_diameter: 0.0762  # drill collar inner diameter [m], read-only
    elements: 10  # finite elements along the collar, read-only
    drillpipe_length: 0.0  # drillpipe length above the collar (0 = none) [m], read-only
    drillpipe_outer_diameter: 0.1016  # drillpipe outer diameter [m], read-only
    drillpipe_inner_diameter: 0.0848  # drillpipe inner diameter [m], read-only
    drillpipe_elements: 10  # finite elements along the drillpipe, read-only
    youngs_modulus: 210000000000.0  # Young's modulus of the steel [Pa], read-only
    density: 7850.0  # density of the steel [kg/m^3], read-only
    poisson_ratio: 0.3  # Poisson's ratio, read-only
    shear_coefficient: cowper  # Timoshenko shear coefficient, read-only
    rotary_inertia: true  # rotary inertia of the sections (off with shear none: Euler-Bernoulli), read-only
    gravity: 9.81  # gravitational acceleration (stress stiffening) [m/s^2], read-only
    gravity_tension: element_top  # gravity tension per element, read-only
    modes: 10  # retained lateral modes N_r, read-only
    rayleigh_alpha: 0.0  # Rayleigh damping, mass part alpha [1/s]
    rayleigh_beta: 0.02  # Rayleigh damping, stiffness part beta [s]
    imbalance: true  # mass imbalance force on
    imbalance_mass: 6587.0  # imbalance mass m_e [kg]
    eccentricity: 0.0127  # imbalance eccentricity e_0 [m]
    drag: true  # mud drag at midspan on
    mud_density: 1500.0  # drilling mud density rho_f [kg/m^3]
    drag_coefficient: 1.0  # mud drag coefficient C_d
    drag_law: velocity_squared  # mud drag law
    stabilizer_damping: 300.0  # damping c_d at each stabilizer [N s/m]
    contact: true  # wellbore contact at the stabilizers on
    clearance: 0.0254  # radial clearance s_0 between stabilizer and wellbore (> 0) [m]
    wellbore_stiffness: 100000000.0  # wellbore contact stiffness k_b (> 0) [N/m]
    friction: true  # Coulomb friction at contact on
    friction_coefficient: 0.2  # wellbore friction coefficient mu_b
    friction_velocity: whirl  # velocity that signs the friction
    friction_whirl_scale: 0.05  # tanh scale of sign(whirl speed) [rad/s]
    friction_slip_scale: 0.005  # tanh scale of sign(slip velocity) [m/s]
    stabilizer_radius: 0.1143  # stabilizer blade radius (slip velocity only) [m]
    torsional_modes: 0  # retained elastic torsional modes N_t (0 = kinematic spin)
    torsional_damping_ratio: 0.02  # damping ratio of the first torsional mode (C = beta K)
    top_drive: kinematic  # top boundary of the torsion (kinematic | inertia)
    top_drive_inertia_kg_m2: 930.0  # top-drive inertia J_td [kg m^2]
    top_drive_kp: 20000.0  # top-drive PI speed loop, proportional gain [N m s/rad]
    top_drive_ki: 10000.0  # top-drive PI speed loop, integral gain [N m/rad]
    wob_n: 97347.0  # weight on bit [N]
    bit_radius_m: 0.155575  # bit radius R_b [m]
    mu_cb: 0.5  # Coulomb bit friction coefficient
    mu_sb: 0.8  # static bit friction coefficient
    gamma_b: 0.9  # velocity-weakening rate of the bit friction
    v_f_rad_s: 1.0  # reference speed of the bit friction's weakening [rad/s]
    stick_band_rad_s: 1.0e-06  # Karnopp stick band D_v [rad/s]
    rtol: 2.0e-05  # integrator relative tolerance
    atol: 1.0e-08  # integrator absolute tolerance (modal units) [sqrt(kg) m]
    max_step_fraction: 0.1  # max step as a fraction of the stiffest period
    steps_per_revolution: 16  # max step is at most one revolution / this

drillstring_analysis:
  ros__parameters:
    interval_revolutions: 0.1  # re-orthonormalisation interval Delta t of the streaming Lyapunov estimator, in spindle revolutions [rev]
    estimator_rate_hz: 200.0  # most samples per simulated second the streaming estimator shadows; faster streams are thinned to it (each skipped sample is still checked) [Hz]
    settling_revolutions: 300.0  # revolutions after an rpm or model change or a time jump before the live verdict [rev]
    lyapunov_threshold: 0.05  # the chaos flag needs lambda_max beyond +-this [1/s]
    flag_hold_intervals: 30  # intervals lambda_max must stay beyond the threshold (and its interval exclude 0) to change the flag
    judge_after_intervals: 50  # intervals accumulated before the flag is judged (tangent vector alignment)
    convergence_tol: 0.05  # relative spread of lambda_max over the last 20 % of the history for 'converged'
    time_jump_s: 1.0  # a gap in simulated time longer than this restarts the estimate [s]
    rpm_steady_s: 0.5  # simulated time the rpm and model must stay unchanged before a forecast [s]
    poincare_phase_rad: 0.0  # spindle phase of the Poincare section [rad]
    section_source: lateral  # midspan motion for the Poincare section and the spectrum: the lateral_state topic, or the modal state itself (half the messages)
    poincare_capacity: 2000  # Poincare points kept
    spectrum_samples: 4096  # lateral samples in the rolling spectrum
    forecast: true  # run the batch analysis at each new operating point
    forecast_settling_revolutions: 2000.0  # forecast: settling revolutions N_s (thesis 2000) [rev]
    forecast_intervals: 500  # forecast: Lyapunov intervals N_t (thesis 500)
    forecast_interval_revolutions: 0.1  # forecast: interval Delta t (thesis 0.1) [rev]
    forecast_worker: process  # where the forecast runs: a worker process (the kernels hold the GIL), a thread, or none, read-only
    diagnostics_period_s: 1.0  # period of /diagnostics [s], read-only
    max_lag_s: 1.0  # lag behind the simulation (last /clock minus last analysed sample) reported as falling behind [s]
    max_backlog_s: 30.0  # simulated time the analysis may fall behind /clock: beyond it the waiting samples are shed (counted as overload) and the estimate restarts at the newest one [s]
    stall_timeout_s: 5.0  # wall time without an analysed sample, while /clock advances, after which /diagnostics goes ERROR and the node re-creates its subscriptions [s]
    source: model  # what the verdict comes from: the model's tangent-space lambda, a measured signal (data path), or both with their agreement in /diagnostics, read-only
    measured_topic: /drillstring/lateral_state  # topic of the measured signal, read-only
    measured_type: sensor_msgs/JointState  # message type of measured_topic, read-only
    measured_field: midspan_x,midspan_y  # field path(s), comma separated (one channel each): data, linear_acceleration.x, position[0] or a JointState name, read-only
    measured_kind: signal  # speed: the first measured field is a bit or surface speed (any unit); also the stick-slip severity, stick fraction, period and flag on /drillstring/stick_slip_severity, /drillstring/stick_slip and /diagnostics, read-only
    window_s: 120.0  # sliding window of the measured signal [s], read-only
    min_window_s: 30.0  # measured signal needed before the first verdict [s], read-only
    update_period_s: 5.0  # period of the measured-signal verdict [s], read-only
    stick_slip_agreement_tol: 0.2  # source:=both with measured_kind:=speed: the model's and the measured stick-slip agree when their torsional regimes are the same and their severities differ by at most this (absolute; 0.2 is well inside the 0.3 between the flag's off and on thresholds), read-only
    whirl_window_s: 10.0  # span of lateral_state the whirl direction, frequency and the lower stabilizer's contact are estimated over (while the torsional regime is stick-slip: whole cycles, see whirl_stick_slip_cycles) [s], read-only
    whirl_stick_slip_cycles: 2  # while the model's torsional regime is stick-slip the whirl window spans the fewest whole cycles of its period at least whirl_window_s long and at least this many, so lateral_regime describes the whole cycle, not its phase, read-only
    whirl_hold_s: 10.0  # sample time a new lateral whirl word (stable, forward or backward whirl) must hold before lateral_regime reports it (chaotic lateral follows the chaos flag's own hold) [s], read-only
    advice: true  # publish /drillstring/rpm_advice: the periodic rpm bands around the current rpm, recomputed on a model change, when the rpm leaves the scan, or on ~/advise, read-only
    dask_scheduler: ""  # where the advice runs: empty = an embedded LocalCluster at the lowest OS priority (nice 19), or a dask scheduler address tcp://HOST:8786, read-only
    advice_workers: 0  # advice: worker processes of the embedded LocalCluster (0 = one per core; at nice 19 they only take the CPU time the live nodes leave idle), read-only
    advice_span_rpm: 15.0  # advice: scan the current rpm +- this [rpm], read-only
    advice_step_rpm: 0.5  # advice: rpm step of the scan [rpm], read-only
    advice_settle_revolutions: 2000.0  # advice: settling revolutions per point (thesis 2000) [rev], read-only

drillstring_recorder:
  ros__parameters:
    output: ''  # MCAP file to write; empty: runs/<node start, UTC>.mcap, read-only
    compression: zstd  # chunk compression (zstd, lz4 or none), read-only
    flush_period_s: 1.0  # longest time a message waits in an open chunk (what a crash can lose) [s], read-only
    exclude_regex: ''  # topics matching this regular expression are not recorded, read-only
    discovery_period_s: 0.5  # how often the graph is polled for new topics [s], read-only
    queue_depth: 1000  # subscription history depth of best-effort topics (reliable: keep all) [messages], read-only
    topics: []  # topics to record; empty: every topic of the graph, read-only
