# Generated from wheelflat_ros/schema/table.py by `make params`.
# Do not edit by hand: change the schema and regenerate.
# Keyed /** so that it applies to track_sim in any namespace.
/**:
  ros__parameters:
    # -- scenario
    # Train speed V (at least 1 km/h: docs/PARAMETERS.md, "What a passage may cost"). [km/h]
    speed_kmh: 100.0
    # Position of the wheel (of axle 1, the leading one, for the wagon) along the track at the start of a passage (sleeper 1 at 0 m; 5.435 m is sleeper 11; the wagon's default puts axle 4 on sleeper 6). [m]
    # (vehicle_model wagon: 13.2175)
    start_position_m: 5.435
    # Position of the wheel (of axle 1 for the wagon) at which a passage ends (the default gives the paper's 0.56 s at 100 km/h; the wagon's ends when axle 4 is where the wheel's passage ends). [m]
    # (vehicle_model wagon: 31.4906)
    end_position_m: 20.9906
    # How the flat's angle at the start of a passage is chosen: 'fixed' uses flat_angle_deg, 'random' draws it uniformly from random_seed.
    flat_angle_mode: 'fixed'
    # Wheel rotation still needed, at the start, to bring the centre of the flat onto the rail (180 = flat at the top of the wheel). [deg]
    flat_angle_deg: 180.0
    # Seed of the flat's random entry angle.
    random_seed: 1
    # -- flat
    # Length L_F of the flat (a chord of the wheel); 0 is a round wheel. [mm]
    flat_length_mm: 100.0
    # Number NH of harmonics of the wheel profile series (Eq. 30); 0 uses the exact chord.
    fourier_harmonics: 401
    # Shape of the flat: 'chord' (a new flat, the chord of flat_length_mm, Eq. 31) or 'rounded' (a worn flat, depth (d/2)(1 - cos 2 pi s/L) over the arc s of rounded_flat_length_mm; flat_length_mm is then not used).
    flat_shape: 'chord'
    # Arc length L of a rounded flat (flat_shape rounded). [mm]
    rounded_flat_length_mm: 100.0
    # Depth d of a rounded flat at its middle (flat_shape rounded). [mm]
    rounded_flat_depth_mm: 1.0
    # Flat length of each wheel, axle 1 (leading) first, with the shape of flat_shape (the chord, or the arc of a rounded flat); 0 is a round wheel.  Empty: axle 1 has the flat of flat_length_mm (rounded_flat_length_mm), the others are round. [mm]
    axle_flat_lengths_mm: []
    # Flat angle of each wheel at the start of a passage (as flat_angle_deg), axle 1 first; empty: every wheel starts at flat_angle_deg (or its own random angle). [deg]
    axle_flat_angles_deg: []
    # -- vehicle
    # 'quarter': the paper's chain of four masses over one wheel (Appendix 2); 'wagon': the four-axle wagon over one rail (car body and two bogies in bounce and pitch, four wheel sets with their contact masses), built from the same per-wheel masses and springs; 'train': the trains of train_file or timetable_file, wagons of that kind coupled through the track (docs/TRAINS.md).
    vehicle_model: 'quarter'
    # Mass of the wheel in contact, m_bg1. [kg]
    contact_mass_kg: 110.0
    # Half the wheel set mass, m_bg2. [kg]
    wheelset_mass_kg: 640.0
    # A quarter of the bogie mass, m_bg3. [kg]
    bogie_mass_kg: 700.0
    # An eighth of the car body with cargo, m_bg4. [kg]
    car_body_mass_kg: 8743.0
    # Spring k_bg12 between m_bg1 and m_bg2. [MN/m]
    wheelset_stiffness_mn_m: 56.0
    # Spring k_bg23 between m_bg2 and m_bg3 (primary suspension). [MN/m]
    bogie_stiffness_mn_m: 6.5
    # Spring k_bg34 between m_bg3 and m_bg4 (secondary suspension). [MN/m]
    car_body_stiffness_mn_m: 2.55
    # Damper c_bg12 between m_bg1 and m_bg2. [kNs/m]
    wheelset_damping_kns_m: 50.0
    # Damper c_bg23 between m_bg2 and m_bg3. [kNs/m]
    bogie_damping_kns_m: 100.0
    # Damper c_bg34 between m_bg3 and m_bg4. [kNs/m]
    car_body_damping_kns_m: 10.0
    # Extra damper between m_bg1 and m_bg2, the paper's C_bg1 (44.2 kNs/m in Table 1, absent from its Appendix 2, so 0 by default). [kNs/m]
    contact_mass_damping_kns_m: 0.0
    # Gravitational acceleration g. [m/s^2]
    gravity_mps2: 9.81
    # -- wagon
    # Distance between the two axles of a bogie (the 18-100 bogie). [m]
    bogie_wheelbase_m: 1.85
    # Distance between the two bogie centres of the wagon. [m]
    bogie_centre_distance_m: 8.65
    # Pitch inertia of the half car body over one rail (mass 4 car_body_mass_kg). [kg m^2]
    car_body_pitch_inertia_kgm2: 482000.0
    # Pitch inertia of the half bogie frame over one rail (mass 2 bogie_mass_kg). [kg m^2]
    bogie_pitch_inertia_kgm2: 760.0
    # Distance of the car body's centre of gravity ahead of (+) or behind (-) the middle between the bogie centres: an off-centre load. [m]
    car_body_load_offset_m: 0.0
    # -- train
    # A train, its vehicles front to back (docs/TRAINS.md), run again and again at speed_kmh, train_headway_s apart, under vehicle_model train; '' for none.
    train_file: ''
    # The trains of a day at the site, each with its speed and headway, played in order and cycled (docs/TRAINS.md), under vehicle_model train; '' for none.
    timetable_file: ''
    # Worker processes that compute a train's passage ahead while the node publishes the one before (vehicle_model train); 0: the node's solver thread computes each as it publishes it.
    solver_workers: 0
    # A Dask scheduler whose workers compute the coming trains instead of local processes (solver_workers trains ahead; the workers must see the train files at the same paths); '' for local ones.
    dask_scheduler_address: ''
    # Quiet track between one train's last axle leaving the section and the next train's first arriving, for train_file (a timetable gives its own). [s]
    train_headway_s: 60.0
    # Quiet track at the start of the day, before its first train arrives: what sets the trains' place on the sample grid (the sample phase), which a detector's peak depends on. [s]
    first_train_delay_s: 0.0
    # Distance from each end of the rail to where a train's wheels start to pass between the static support and the rail (5 sleeper spacings: the rail end is soft within about 2.5/beta of it, docs/MODEL.md). [m]
    section_inset_m: 2.7175
    # Length over which a train's wheel passes from the static support to the rail and back (4 sleeper spacings: the transfer takes 78 ms at 100 km/h, long against the track's slowest mode, docs/MODEL.md). [m]
    section_ramp_m: 2.174
    # -- wheel
    # Nominal wheel radius R_W0. [m]
    wheel_radius_m: 0.495
    # Elastic modulus E_W. [GPa]
    wheel_youngs_modulus_gpa: 210.0
    # Poisson's ratio nu_W.
    wheel_poisson_ratio: 0.3
    # Order n of a polygonal (out-of-round) wheel, harmonics per revolution; 0 is none.
    wheel_polygon_order: 0
    # Radial amplitude of the polygon: r += a cos(n theta + phase), added to the flat. [mm]
    wheel_polygon_amplitude_mm: 0.0
    # Phase of the polygon relative to the centre of the flat. [deg]
    wheel_polygon_phase_deg: 0.0
    # -- contact
    # Wheel-rail contact: 'distributed' (NP points of a window moving with the wheel, Eqs. 32-50) or 'hertz' (one point, Eq. 36).
    contact_model: 'distributed'
    # Number NP of points of the contact window.
    contact_points: 1001
    # A sound wheel (no flat, no out-of-roundness) uses every n-th point of the contact window, each standing for n points; flatted and out-of-round wheels use every point.  0: the vehicle model's choice, every point for the quarter model, every 4th for the wagon (docs/MODEL.md, section "The sound wheels' window points").
    sound_wheel_point_stride: 0
    # Half-width of the contact window beyond half the flat length. [mm]
    contact_margin_mm: 30.0
    # Speed restitution coefficient e of the contact damping (Eq. 40).
    restitution_coefficient: 0.65
    # Penetration rate delta_max of the contact damping (Eq. 40). [m/s]
    max_penetration_rate_mps: 10.0
    # Wheel-rail friction coefficient mu.
    friction_coefficient: 0.3
    # Slip eps0 of the regularised friction law mu*tanh(eps/eps0).
    friction_slip_scale: 0.001
    # -- rail
    # Elastic modulus E_R. [GPa]
    rail_youngs_modulus_gpa: 206.0
    # Poisson's ratio nu_R.
    rail_poisson_ratio: 0.3
    # Second moment of area J_yR of the rail. [m^4]
    rail_second_moment_m4: 3.54e-05
    # Cross-section area A_R of the rail. [m^2]
    rail_area_m2: 0.008265
    # Rail density rho_R. [kg/m^3]
    rail_density_kg_m3: 7850.0
    # Axial force F_a in the rail, tension positive (Eq. 5). [kN]
    rail_axial_force_kn: 0.0
    # Mass-proportional Rayleigh damping alpha of the rail (Eq. 7). [1/s]
    rail_rayleigh_alpha_per_s: 0.0
    # Stiffness-proportional Rayleigh damping beta of the rail (Eq. 7). [s]
    rail_rayleigh_beta_s: 0.0
    # Height h of the running surface above the rail neutral axis (R65 rail), used only for the slip output (Eq. 63). [mm]
    rail_head_height_mm: 98.7
    # -- track
    # Number of sleepers (the wagon needs a longer track, so that it stands on it whole at the start and end of a passage).
    # (vehicle_model wagon: 64)
    n_sleepers: 41
    # Sleeper spacing L_p. [m]
    sleeper_spacing_m: 0.5435
    # Rail beam elements between two sleepers.
    elements_per_bay: 10
    # Rail pad stiffness k_pad. [MN/m]
    pad_stiffness_mn_m: 140.0
    # Rail pad damping c_pad. [kNs/m]
    pad_damping_kns_m: 45.0
    # Sleeper mass m_sl (one rail). [kg]
    sleeper_mass_kg: 265.0
    # Ballast mass m_s1. [kg]
    ballast_mass_1_kg: 500.0
    # Ballast mass m_s2. [kg]
    ballast_mass_2_kg: 300.0
    # Ballast mass m_s3. [kg]
    ballast_mass_3_kg: 200.0
    # Spring sleeper - ballast 1. [MN/m]
    k_s01_mn_m: 180.0
    # Spring ballast 1 - ballast 2. [MN/m]
    k_s12_mn_m: 170.0
    # Spring ballast 2 - ballast 3. [MN/m]
    k_s23_mn_m: 160.0
    # Spring ballast 3 - ground. [MN/m]
    k_s34_mn_m: 150.0
    # Damper sleeper - ballast 1. [kNs/m]
    c_s01_kns_m: 90.0
    # Damper ballast 1 - ballast 2. [kNs/m]
    c_s12_kns_m: 70.0
    # Damper ballast 2 - ballast 3. [kNs/m]
    c_s23_kns_m: 60.0
    # Damper ballast 3 - ground. [kNs/m]
    c_s34_kns_m: 50.0
    # Shear spring between ballast 1 masses of neighbouring sleepers. [MN/m]
    k_s11_mn_m: 15.0
    # Shear spring between ballast 2 masses of neighbouring sleepers. [MN/m]
    k_s22_mn_m: 16.0
    # Shear spring between ballast 3 masses of neighbouring sleepers. [MN/m]
    k_s33_mn_m: 17.0
    # Shear damper between ballast 1 masses of neighbouring sleepers. [kNs/m]
    c_s11_kns_m: 10.0
    # Shear damper between ballast 2 masses of neighbouring sleepers. [kNs/m]
    c_s22_kns_m: 13.0
    # Shear damper between ballast 3 masses of neighbouring sleepers. [kNs/m]
    c_s33_kns_m: 15.0
    # Sleepers (1-based) hanging under the rail with a gap (Eqs. 15-17); their pads carry no tension.
    voided_sleepers: []
    # Gap Delta_sl at the voided sleepers. [mm]
    void_gap_mm: 0.0
    # Load the track with the weight of rail, sleepers and ballast too (the paper loads it with the vehicle only).
    track_self_weight: false
    # -- irregularity
    # Measured vertical unevenness of the rail: a CSV file with the columns x_m,dz_mm at an even spacing, read once at start-up; '' for none.
    rail_profile_csv: ''
    # Position in the profile file's x_m that lies under sleeper 1. [m]
    rail_profile_offset_m: 0.0
    # Synthetic unevenness drawn from a track spectrum: US FRA classes 1-6 ('fra1'..'fra6') or the German low/high disturbance spectra.
    rail_psd: 'none'
    # Seed of the random phases of rail_psd and rail_roughness.
    rail_psd_seed: 1
    # Shortest wavelength of the synthetic unevenness. [m]
    rail_psd_min_wavelength_m: 1.0
    # Longest wavelength of the synthetic unevenness. [m]
    rail_psd_max_wavelength_m: 50.0
    # Short-wave rail roughness: 'iso3095' draws it at the ISO 3095 limit spectrum.
    rail_roughness: 'none'
    # Depth d of a dipped weld or joint, -(d/2)(1 + cos 2 pi (x - x_w)/L); 0 is none. [mm]
    weld_dip_depth_mm: 0.0
    # Length L of the dipped weld. [mm]
    weld_dip_length_mm: 500.0
    # Centre x_w of the dipped weld (the default is the crib between sleepers 31 and 32). [m]
    weld_position_m: 16.57675
    # Amplitude a (half the peak-to-peak) of rail corrugation a sin(2 pi (x - x_0)/lambda); 0 is none. [mm]
    corrugation_amplitude_mm: 0.0
    # Wavelength lambda of the corrugation. [mm]
    corrugation_wavelength_mm: 50.0
    # Where the corrugation begins (x_0); it ends at a whole wavelength before corrugation_end_m. [m]
    corrugation_start_m: 0.0
    # Where the corrugation ends (at most the track end). [m]
    corrugation_end_m: 10000.0
    # Depth of a squat, a short local dip of the running surface; 0 is none. [mm]
    squat_depth_mm: 0.0
    # Length of the squat. [mm]
    squat_length_mm: 40.0
    # Centre of the squat (the default is the crib between sleepers 30 and 31). [m]
    squat_position_m: 16.03325
    # -- solver
    # Newmark time step dt (the paper's is 1e-6 s; docs/MODEL.md shows the peaks converged at the default). [s]
    time_step_s: 5.0e-05
    # Newton-Raphson stops when no contact unknown moves by more than this. [m]
    newton_tolerance_m: 1.0e-11
    # Newton-Raphson iterations allowed in one step before the run fails.
    newton_max_iterations: 30
    # -- output
    # Rate of the published sensor samples, in simulated time (at most 1/dt). [Hz]
    sample_rate_hz: 2000.0
    # Simulated seconds per wall-clock second the node holds; 0 runs as fast as possible.
    real_time_factor: 1.0
    # Publish /clock in simulated time.
    publish_clock: true
    # Sleepers (1-based) whose pad force is published on track/sleepers.
    instrumented_sleepers: [27, 28, 29, 30, 31, 32, 33, 34, 35, 36]
    # -- site
    # Cribs (crib k lies between sleepers k and k+1) with a shear strain bridge on the rail web at their centre, read as EI w''' of the rail (track/shear_bridges); the default flanks each instrumented sleeper.
    shear_bridge_cribs: [26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36]
    # x of each rail-foot accelerometer along the track (track/rail_accel_k, k = 1, 2, ...); the default: above sleeper 31 and at the centre of crib 31. [m]
    rail_accelerometer_positions_m: [16.305, 16.57675]
    # -- output
    # Rate, in wall time, of the MarkerArray on track/markers (the rail, the sleepers, the wheels, the contact forces) for rviz2 or Foxglove; 0 publishes none. [Hz]
    marker_rate_hz: 5.0
    # Factor on the displacements that track/markers draws (the sizes are true).
    marker_exaggeration: 100.0
    # -- daq
    # 'ideal': the sensor topics carry the model's exact values, picked at the sample steps; 'daq': each measured channel goes through its transducer and the acquisition chain (gain and offset errors, noise, anti-alias filter, ADC), and the force channels get a peak-hold topic.
    sensor_model: 'ideal'
    # Seed of the acquisition chain's noise and of each channel's gain and offset errors.
    sensor_seed: 7
    # Resolution of the ADC over each chain's range.
    daq_adc_bits: 16
    # Order of the Butterworth anti-alias low-pass before decimation.
    daq_antialias_order: 8
    # Cut-off (-3 dB) of the anti-alias low-pass as a fraction of the published sample rate (0.4: 800 Hz at 2 kHz).
    daq_antialias_cutoff_ratio: 0.4
    # Full scale +- of the rail-seat load cell chain: the ADC range, where it clips. [kN]
    load_cell_range_kn: 250.0
    # One-sided density of the white noise added to each rail-seat load cell channel. [N/sqrt(Hz)]
    load_cell_noise_n_rthz: 2.0
    # Sensitivity tolerance of the rail-seat load cells: each channel's gain error is drawn from sensor_seed uniformly within +- this fraction.
    load_cell_gain_error: 0.01
    # Offset tolerance of the rail-seat load cells: each channel's offset is drawn uniformly within +- this. [kN]
    load_cell_offset_kn: 0.5
    # -3 dB band of the rail-seat load cell itself (2nd-order low-pass); 0 is a flat response. [Hz]
    load_cell_bandwidth_hz: 0.0
    # Full scale +- of the shear bridge chain: the ADC range, where it clips. [kN]
    shear_bridge_range_kn: 400.0
    # One-sided density of the white noise added to each shear bridge channel. [N/sqrt(Hz)]
    shear_bridge_noise_n_rthz: 2.0
    # Sensitivity tolerance of the shear bridges: each channel's gain error is drawn from sensor_seed uniformly within +- this fraction.
    shear_bridge_gain_error: 0.02
    # Offset tolerance of the shear bridges: each channel's offset is drawn uniformly within +- this. [kN]
    shear_bridge_offset_kn: 0.5
    # -3 dB band of the shear bridge itself (2nd-order low-pass); 0 is a flat response. [Hz]
    shear_bridge_bandwidth_hz: 0.0
    # Full scale +- of the axlebox accelerometer chain: the ADC range, where it clips. [m/s^2]
    axlebox_accel_range_mps2: 4903.325
    # One-sided density of the white noise added to each axlebox accelerometer channel. [m/s^2/sqrt(Hz)]
    axlebox_accel_noise_mps2_rthz: 0.01
    # Sensitivity tolerance of the axlebox accelerometers: each channel's gain error is drawn from sensor_seed uniformly within +- this fraction.
    axlebox_accel_gain_error: 0.02
    # Offset tolerance of the axlebox accelerometers: each channel's offset is drawn uniformly within +- this. [m/s^2]
    axlebox_accel_offset_mps2: 0.0
    # -3 dB band of the axlebox accelerometer itself (2nd-order low-pass); 0 is a flat response. [Hz]
    axlebox_accel_bandwidth_hz: 1000.0
    # Full scale +- of the rail-foot accelerometer chain: the ADC range, where it clips. [m/s^2]
    rail_accel_range_mps2: 9806.65
    # One-sided density of the white noise added to each rail-foot accelerometer channel. [m/s^2/sqrt(Hz)]
    rail_accel_noise_mps2_rthz: 0.02
    # Sensitivity tolerance of the rail-foot accelerometers: each channel's gain error is drawn from sensor_seed uniformly within +- this fraction.
    rail_accel_gain_error: 0.02
    # Offset tolerance of the rail-foot accelerometers: each channel's offset is drawn uniformly within +- this. [m/s^2]
    rail_accel_offset_mps2: 0.0
    # -3 dB band of the rail-foot accelerometer itself (2nd-order low-pass); 0 is a flat response. [Hz]
    rail_accel_bandwidth_hz: 5000.0
    # -- site
    # Peak wheel load at which site/passage_report's status turns WARN (Sweden's 350 kN stop limit). [kN]
    report_warn_kn: 350.0
    # Peak wheel load at which the status turns ERROR (the US 90 kips, 400 kN, in-service limit; 80 kips, 356 kN, is the shop limit). [kN]
    report_error_kn: 400.0
