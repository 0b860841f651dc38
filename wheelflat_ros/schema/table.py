# Copyright 2026 The wheelflat_ros Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The parameter table: every parameter of wheelflat_ros, declared once, with its group."""

from typing import Any, Dict, Tuple


from .parameter import _p, Parameter


# ---------------------------------------------------------------------------
# The schema.  Groups: scenario, flat, vehicle, wheel, contact, rail, track,
# solver, output.  Symbols in brackets are the paper's (Table 1).
# ---------------------------------------------------------------------------
PARAMETERS: Tuple[Parameter, ...] = (
    # -- scenario ----------------------------------------------------------
    _p('speed_kmh', 'float', 100.0, 'km/h', 'Train speed V (at least 1 km/h: docs/PARAMETERS.md, '
       '"What a passage may cost").', 'scenario',
       min=1.0, max=300.0),
    _p('start_position_m', 'float', 5.435, 'm',
       'Position of the wheel (of axle 1, the leading one, for the wagon) along the track '
       'at the start of a passage (sleeper 1 at 0 m; 5.435 m is sleeper 11; the '
       "wagon's default puts axle 4 on sleeper 6).", 'scenario', min=0.0, max=1e4,
       wagon_default=13.2175),
    _p('end_position_m', 'float', 20.9906, 'm',
       'Position of the wheel (of axle 1 for the wagon) at which a passage ends (the '
       "default gives the paper's 0.56 s at 100 km/h; the wagon's ends when axle 4 is "
       "where the wheel's passage ends).", 'scenario', min=0.0, max=1e4,
       wagon_default=31.4906),
    _p('flat_angle_mode', 'str', 'fixed', '',
       "How the flat's angle at the start of a passage is chosen: 'fixed' uses "
       "flat_angle_deg, 'random' draws it uniformly from random_seed.",
       'scenario', choices=('fixed', 'random')),
    _p('flat_angle_deg', 'float', 180.0, 'deg',
       'Wheel rotation still needed, at the start, to bring the centre of the '
       'flat onto the rail (180 = flat at the top of the wheel).',
       'scenario', min=0.0, max=360.0),
    _p('random_seed', 'int', 1, '', "Seed of the flat's random entry angle.",
       'scenario', min=0, max=2**31 - 1),
    # -- flat ---------------------------------------------------------------
    _p('flat_length_mm', 'float', 100.0, 'mm',
       'Length L_F of the flat (a chord of the wheel); 0 is a round wheel.',
       'flat', min=0.0, max=400.0),
    _p('fourier_harmonics', 'int', 401, '',
       'Number NH of harmonics of the wheel profile series (Eq. 30); 0 uses the '
       'exact chord.', 'flat', min=0, max=4000),
    _p('flat_shape', 'str', 'chord', '',
       "Shape of the flat: 'chord' (a new flat, the chord of flat_length_mm, Eq. 31) or "
       "'rounded' (a worn flat, depth (d/2)(1 - cos 2 pi s/L) over the arc s of "
       'rounded_flat_length_mm; flat_length_mm is then not used).', 'flat',
       choices=('chord', 'rounded')),
    _p('rounded_flat_length_mm', 'float', 100.0, 'mm',
       'Arc length L of a rounded flat (flat_shape rounded).', 'flat',
       min=0.0, max=400.0, exclusive_min=True),
    _p('rounded_flat_depth_mm', 'float', 1.0, 'mm',
       'Depth d of a rounded flat at its middle (flat_shape rounded).', 'flat',
       min=0.0, max=10.0),
    _p('axle_flat_lengths_mm', 'float_list', [], 'mm',
       'Flat length of each wheel, axle 1 (leading) first, with the shape of flat_shape '
       '(the chord, or the arc of a rounded flat); 0 is a round wheel.  Empty: axle 1 '
       'has the flat of flat_length_mm (rounded_flat_length_mm), the others are round.',
       'flat', min=0.0, max=400.0),
    _p('axle_flat_angles_deg', 'float_list', [], 'deg',
       'Flat angle of each wheel at the start of a passage (as flat_angle_deg), axle 1 '
       'first; empty: every wheel starts at flat_angle_deg (or its own random angle).',
       'flat', min=0.0, max=360.0),
    # -- vehicle (Appendix 2) ----------------------------------------------
    _p('vehicle_model', 'str', 'quarter', '',
       "'quarter': the paper's chain of four masses over one wheel (Appendix 2); "
       "'wagon': the four-axle wagon over one rail (car body and two bogies in bounce "
       'and pitch, four wheel sets with their contact masses), built from the same '
       "per-wheel masses and springs; 'train': the trains of train_file or "
       'timetable_file, wagons of that kind coupled through the track (docs/TRAINS.md).',
       'vehicle', live=False, choices=('quarter', 'wagon', 'train')),
    _p('contact_mass_kg', 'float', 110.0, 'kg', 'Mass of the wheel in contact, m_bg1.',
       'vehicle', min=0.0, max=1e4, exclusive_min=True),
    _p('wheelset_mass_kg', 'float', 640.0, 'kg', 'Half the wheel set mass, m_bg2.',
       'vehicle', min=0.0, max=1e5, exclusive_min=True),
    _p('bogie_mass_kg', 'float', 700.0, 'kg', 'A quarter of the bogie mass, m_bg3.',
       'vehicle', min=0.0, max=1e5, exclusive_min=True),
    _p('car_body_mass_kg', 'float', 8743.0, 'kg',
       'An eighth of the car body with cargo, m_bg4.', 'vehicle',
       min=0.0, max=1e6, exclusive_min=True),
    _p('wheelset_stiffness_mn_m', 'float', 56.0, 'MN/m',
       'Spring k_bg12 between m_bg1 and m_bg2.', 'vehicle',
       min=0.0, max=1e5, exclusive_min=True),
    _p('bogie_stiffness_mn_m', 'float', 6.5, 'MN/m',
       'Spring k_bg23 between m_bg2 and m_bg3 (primary suspension).', 'vehicle',
       min=0.0, max=1e5, exclusive_min=True),
    _p('car_body_stiffness_mn_m', 'float', 2.55, 'MN/m',
       'Spring k_bg34 between m_bg3 and m_bg4 (secondary suspension).', 'vehicle',
       min=0.0, max=1e5, exclusive_min=True),
    _p('wheelset_damping_kns_m', 'float', 50.0, 'kNs/m',
       'Damper c_bg12 between m_bg1 and m_bg2.', 'vehicle', min=0.0, max=1e5),
    _p('bogie_damping_kns_m', 'float', 100.0, 'kNs/m',
       'Damper c_bg23 between m_bg2 and m_bg3.', 'vehicle', min=0.0, max=1e5),
    _p('car_body_damping_kns_m', 'float', 10.0, 'kNs/m',
       'Damper c_bg34 between m_bg3 and m_bg4.', 'vehicle', min=0.0, max=1e5),
    _p('contact_mass_damping_kns_m', 'float', 0.0, 'kNs/m',
       "Extra damper between m_bg1 and m_bg2, the paper's C_bg1 (44.2 kNs/m in "
       'Table 1, absent from its Appendix 2, so 0 by default).', 'vehicle',
       min=0.0, max=1e5),
    _p('gravity_mps2', 'float', 9.81, 'm/s^2', 'Gravitational acceleration g.',
       'vehicle', min=0.0, max=20.0, exclusive_min=True),
    # -- wagon (vehicle_model wagon) --------------------------------------------
    _p('bogie_wheelbase_m', 'float', 1.85, 'm',
       'Distance between the two axles of a bogie (the 18-100 bogie).', 'wagon',
       live=False, min=0.5, max=5.0),
    _p('bogie_centre_distance_m', 'float', 8.65, 'm',
       'Distance between the two bogie centres of the wagon.', 'wagon', live=False,
       min=1.0, max=100.0),
    _p('car_body_pitch_inertia_kgm2', 'float', 4.82e5, 'kg m^2',
       'Pitch inertia of the half car body over one rail (mass 4 car_body_mass_kg).',
       'wagon', live=False, min=0.0, max=1e9, exclusive_min=True),
    _p('bogie_pitch_inertia_kgm2', 'float', 760.0, 'kg m^2',
       'Pitch inertia of the half bogie frame over one rail (mass 2 bogie_mass_kg).',
       'wagon', live=False, min=0.0, max=1e7, exclusive_min=True),
    _p('car_body_load_offset_m', 'float', 0.0, 'm',
       "Distance of the car body's centre of gravity ahead of (+) or behind (-) the "
       'middle between the bogie centres: an off-centre load.', 'wagon', live=False,
       min=-50.0, max=50.0),
    # -- train (a consist over the section) -------------------------------------
    _p('train_file', 'path', '', '',
       "A train, its vehicles front to back (docs/TRAINS.md), run again and again at "
       "speed_kmh, train_headway_s apart, under vehicle_model train; '' for none.",
       'train', live=False),
    _p('timetable_file', 'path', '', '',
       'The trains of a day at the site, each with its speed and headway, played in order '
       "and cycled (docs/TRAINS.md), under vehicle_model train; '' for none.", 'train',
       live=False),
    _p('solver_workers', 'int', 0, '',
       "Worker processes that compute a train's passage ahead while the node publishes "
       "the one before (vehicle_model train); 0: the node's solver thread computes each "
       'as it publishes it.', 'train', live=False, min=0, max=16),
    _p('dask_scheduler_address', 'address', '', '',
       "A Dask scheduler whose workers compute the coming trains instead of local "
       "processes (solver_workers trains ahead; the workers must see the train files at "
       "the same paths); '' for local ones.", 'train', live=False),
    _p('train_headway_s', 'float', 60.0, 's',
       "Quiet track between one train's last axle leaving the section and the next "
       "train's first arriving, for train_file (a timetable gives its own).", 'train',
       min=0.0, max=86400.0),
    _p('first_train_delay_s', 'float', 0.0, 's',
       "Quiet track at the start of the day, before its first train arrives: what "
       "sets the trains' place on the sample grid (the sample phase), which a detector's "
       'peak depends on.', 'train', live=False, min=0.0, max=86400.0),
    _p('section_inset_m', 'float', 2.7175, 'm',
       "Distance from each end of the rail to where a train's wheels start to pass "
       'between the static support and the rail (5 sleeper spacings: the rail end is '
       'soft within about 2.5/beta of it, docs/MODEL.md).', 'train', live=False,
       min=0.0, max=1e3),
    _p('section_ramp_m', 'float', 2.174, 'm',
       "Length over which a train's wheel passes from the static support to the rail "
       'and back (4 sleeper spacings: the transfer takes 78 ms at 100 km/h, long '
       "against the track's slowest mode, docs/MODEL.md).", 'train', live=False,
       min=0.0, max=1e3, exclusive_min=True),
    # -- wheel ----------------------------------------------------------------
    _p('wheel_radius_m', 'float', 0.495, 'm', 'Nominal wheel radius R_W0.', 'wheel',
       min=0.1, max=1.5),
    _p('wheel_youngs_modulus_gpa', 'float', 210.0, 'GPa', 'Elastic modulus E_W.',
       'wheel', min=1.0, max=1000.0),
    _p('wheel_poisson_ratio', 'float', 0.30, '', "Poisson's ratio nu_W.", 'wheel',
       min=0.0, max=0.49),
    _p('wheel_polygon_order', 'int', 0, '',
       'Order n of a polygonal (out-of-round) wheel, harmonics per revolution; 0 is '
       'none.', 'wheel', min=0, max=60),
    _p('wheel_polygon_amplitude_mm', 'float', 0.0, 'mm',
       'Radial amplitude of the polygon: r += a cos(n theta + phase), added to the '
       'flat.', 'wheel', min=0.0, max=2.0),
    _p('wheel_polygon_phase_deg', 'float', 0.0, 'deg',
       'Phase of the polygon relative to the centre of the flat.', 'wheel',
       min=0.0, max=360.0),
    # -- contact ---------------------------------------------------------------
    _p('contact_model', 'str', 'distributed', '',
       "Wheel-rail contact: 'distributed' (NP points of a window moving with the "
       "wheel, Eqs. 32-50) or 'hertz' (one point, Eq. 36).", 'contact',
       choices=('distributed', 'hertz')),
    _p('contact_points', 'int', 1001, '',
       'Number NP of points of the contact window.', 'contact', live=False,
       min=3, max=20001),
    _p('sound_wheel_point_stride', 'int', 0, '',
       'A sound wheel (no flat, no out-of-roundness) uses every n-th point of the '
       'contact window, each standing for n points; flatted and out-of-round wheels '
       "use every point.  0: the vehicle model's choice, every point for the quarter "
       "model, every 4th for the wagon (docs/MODEL.md, section \"The sound wheels' "
       "window points\").", 'contact', live=False, min=0, max=16),
    _p('contact_margin_mm', 'float', 30.0, 'mm',
       'Half-width of the contact window beyond half the flat length.', 'contact',
       live=False, min=5.0, max=200.0),
    _p('restitution_coefficient', 'float', 0.65, '',
       'Speed restitution coefficient e of the contact damping (Eq. 40).', 'contact',
       min=0.0, max=1.0),
    _p('max_penetration_rate_mps', 'float', 10.0, 'm/s',
       'Penetration rate delta_max of the contact damping (Eq. 40).', 'contact',
       min=0.0, max=1e4, exclusive_min=True),
    _p('friction_coefficient', 'float', 0.3, '', 'Wheel-rail friction coefficient mu.',
       'contact', min=0.0, max=2.0),
    _p('friction_slip_scale', 'float', 1e-3, '',
       'Slip eps0 of the regularised friction law mu*tanh(eps/eps0).', 'contact',
       min=0.0, max=1.0, exclusive_min=True),
    # -- rail (Eqs. 1-14) -------------------------------------------------------
    _p('rail_youngs_modulus_gpa', 'float', 206.0, 'GPa', 'Elastic modulus E_R.',
       'rail', live=False, min=1.0, max=1000.0),
    _p('rail_poisson_ratio', 'float', 0.30, '', "Poisson's ratio nu_R.", 'rail',
       min=0.0, max=0.49),
    _p('rail_second_moment_m4', 'float', 3.54e-5, 'm^4',
       'Second moment of area J_yR of the rail.', 'rail', live=False,
       min=0.0, max=1.0, exclusive_min=True),
    _p('rail_area_m2', 'float', 82.65e-4, 'm^2', 'Cross-section area A_R of the rail.',
       'rail', live=False, min=0.0, max=1.0, exclusive_min=True),
    _p('rail_density_kg_m3', 'float', 7850.0, 'kg/m^3', 'Rail density rho_R.', 'rail',
       live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('rail_axial_force_kn', 'float', 0.0, 'kN',
       'Axial force F_a in the rail, tension positive (Eq. 5).', 'rail', live=False,
       min=-5000.0, max=5000.0),
    _p('rail_rayleigh_alpha_per_s', 'float', 0.0, '1/s',
       'Mass-proportional Rayleigh damping alpha of the rail (Eq. 7).', 'rail',
       live=False, min=0.0, max=1e4),
    _p('rail_rayleigh_beta_s', 'float', 0.0, 's',
       'Stiffness-proportional Rayleigh damping beta of the rail (Eq. 7).', 'rail',
       live=False, min=0.0, max=1e-2),
    _p('rail_head_height_mm', 'float', 98.7, 'mm',
       'Height h of the running surface above the rail neutral axis (R65 rail), '
       'used only for the slip output (Eq. 63).', 'rail', min=0.0, max=500.0),
    # -- track (Eqs. 15-23, Appendix 1) ----------------------------------------
    _p('n_sleepers', 'int', 41, '', 'Number of sleepers (the wagon needs a longer '
       'track, so that it stands on it whole at the start and end of a passage).',
       'track', live=False, min=3, max=2001, wagon_default=64),
    _p('sleeper_spacing_m', 'float', 0.5435, 'm', 'Sleeper spacing L_p.', 'track',
       live=False, min=0.1, max=2.0),
    _p('elements_per_bay', 'int', 10, '', 'Rail beam elements between two sleepers.',
       'track', live=False, min=1, max=100),
    _p('pad_stiffness_mn_m', 'float', 140.0, 'MN/m', 'Rail pad stiffness k_pad.',
       'track', live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('pad_damping_kns_m', 'float', 45.0, 'kNs/m', 'Rail pad damping c_pad.', 'track',
       live=False, min=0.0, max=1e5),
    _p('sleeper_mass_kg', 'float', 265.0, 'kg', 'Sleeper mass m_sl (one rail).',
       'track', live=False, min=0.0, max=1e4, exclusive_min=True),
    _p('ballast_mass_1_kg', 'float', 500.0, 'kg', 'Ballast mass m_s1.', 'track',
       live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('ballast_mass_2_kg', 'float', 300.0, 'kg', 'Ballast mass m_s2.', 'track',
       live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('ballast_mass_3_kg', 'float', 200.0, 'kg', 'Ballast mass m_s3.', 'track',
       live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('k_s01_mn_m', 'float', 180.0, 'MN/m', 'Spring sleeper - ballast 1.', 'track',
       live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('k_s12_mn_m', 'float', 170.0, 'MN/m', 'Spring ballast 1 - ballast 2.', 'track',
       live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('k_s23_mn_m', 'float', 160.0, 'MN/m', 'Spring ballast 2 - ballast 3.', 'track',
       live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('k_s34_mn_m', 'float', 150.0, 'MN/m', 'Spring ballast 3 - ground.', 'track',
       live=False, min=0.0, max=1e5, exclusive_min=True),
    _p('c_s01_kns_m', 'float', 90.0, 'kNs/m', 'Damper sleeper - ballast 1.', 'track',
       live=False, min=0.0, max=1e5),
    _p('c_s12_kns_m', 'float', 70.0, 'kNs/m', 'Damper ballast 1 - ballast 2.', 'track',
       live=False, min=0.0, max=1e5),
    _p('c_s23_kns_m', 'float', 60.0, 'kNs/m', 'Damper ballast 2 - ballast 3.', 'track',
       live=False, min=0.0, max=1e5),
    _p('c_s34_kns_m', 'float', 50.0, 'kNs/m', 'Damper ballast 3 - ground.', 'track',
       live=False, min=0.0, max=1e5),
    _p('k_s11_mn_m', 'float', 15.0, 'MN/m',
       'Shear spring between ballast 1 masses of neighbouring sleepers.', 'track',
       live=False, min=0.0, max=1e5),
    _p('k_s22_mn_m', 'float', 16.0, 'MN/m',
       'Shear spring between ballast 2 masses of neighbouring sleepers.', 'track',
       live=False, min=0.0, max=1e5),
    _p('k_s33_mn_m', 'float', 17.0, 'MN/m',
       'Shear spring between ballast 3 masses of neighbouring sleepers.', 'track',
       live=False, min=0.0, max=1e5),
    _p('c_s11_kns_m', 'float', 10.0, 'kNs/m',
       'Shear damper between ballast 1 masses of neighbouring sleepers.', 'track',
       live=False, min=0.0, max=1e5),
    _p('c_s22_kns_m', 'float', 13.0, 'kNs/m',
       'Shear damper between ballast 2 masses of neighbouring sleepers.', 'track',
       live=False, min=0.0, max=1e5),
    _p('c_s33_kns_m', 'float', 15.0, 'kNs/m',
       'Shear damper between ballast 3 masses of neighbouring sleepers.', 'track',
       live=False, min=0.0, max=1e5),
    _p('voided_sleepers', 'int_list', [], '',
       'Sleepers (1-based) hanging under the rail with a gap (Eqs. 15-17); their pads '
       'carry no tension.', 'track', live=False, min=1, max=2001),
    _p('void_gap_mm', 'float', 0.0, 'mm', 'Gap Delta_sl at the voided sleepers.',
       'track', live=False, min=0.0, max=20.0),
    _p('track_self_weight', 'bool', False, '',
       'Load the track with the weight of rail, sleepers and ballast too (the '
       'paper loads it with the vehicle only).', 'track', live=False),
    # -- rail irregularities (Eqs. 24-29, 32, 34, 41-43) --------------------------
    _p('rail_profile_csv', 'path', '', '',
       'Measured vertical unevenness of the rail: a CSV file with the columns x_m,dz_mm '
       "at an even spacing, read once at start-up; '' for none.", 'irregularity',
       live=False),
    _p('rail_profile_offset_m', 'float', 0.0, 'm',
       "Position in the profile file's x_m that lies under sleeper 1.", 'irregularity',
       live=False, min=-1e6, max=1e6),
    _p('rail_psd', 'str', 'none', '',
       'Synthetic unevenness drawn from a track spectrum: US FRA classes 1-6 '
       "('fra1'..'fra6') or the German low/high disturbance spectra.", 'irregularity',
       choices=('none', 'fra1', 'fra2', 'fra3', 'fra4', 'fra5', 'fra6', 'german_low',
                'german_high')),
    _p('rail_psd_seed', 'int', 1, '',
       'Seed of the random phases of rail_psd and rail_roughness.', 'irregularity',
       min=0, max=2**31 - 1),
    _p('rail_psd_min_wavelength_m', 'float', 1.0, 'm',
       'Shortest wavelength of the synthetic unevenness.', 'irregularity',
       min=0.1, max=1000.0),
    _p('rail_psd_max_wavelength_m', 'float', 50.0, 'm',
       'Longest wavelength of the synthetic unevenness.', 'irregularity',
       min=0.1, max=1000.0),
    _p('rail_roughness', 'str', 'none', '',
       "Short-wave rail roughness: 'iso3095' draws it at the ISO 3095 limit spectrum.",
       'irregularity', choices=('none', 'iso3095')),
    _p('weld_dip_depth_mm', 'float', 0.0, 'mm',
       'Depth d of a dipped weld or joint, -(d/2)(1 + cos 2 pi (x - x_w)/L); 0 is none.',
       'irregularity', min=0.0, max=10.0),
    _p('weld_dip_length_mm', 'float', 500.0, 'mm', 'Length L of the dipped weld.',
       'irregularity', min=10.0, max=5000.0),
    _p('weld_position_m', 'float', 16.57675, 'm',
       'Centre x_w of the dipped weld (the default is the crib between sleepers 31 and '
       '32).', 'irregularity', min=0.0, max=1e4),
    _p('corrugation_amplitude_mm', 'float', 0.0, 'mm',
       'Amplitude a (half the peak-to-peak) of rail corrugation a sin(2 pi (x - x_0)/lambda); '
       '0 is none.', 'irregularity', min=0.0, max=2.0),
    _p('corrugation_wavelength_mm', 'float', 50.0, 'mm', 'Wavelength lambda of the '
       'corrugation.', 'irregularity', min=10.0, max=2000.0),
    _p('corrugation_start_m', 'float', 0.0, 'm',
       'Where the corrugation begins (x_0); it ends at a whole wavelength before '
       'corrugation_end_m.', 'irregularity', min=0.0, max=1e4),
    _p('corrugation_end_m', 'float', 1e4, 'm', 'Where the corrugation ends (at most the '
       'track end).', 'irregularity', min=0.0, max=1e4),
    _p('squat_depth_mm', 'float', 0.0, 'mm',
       'Depth of a squat, a short local dip of the running surface; 0 is none.',
       'irregularity', min=0.0, max=5.0),
    _p('squat_length_mm', 'float', 40.0, 'mm', 'Length of the squat.', 'irregularity',
       min=5.0, max=200.0),
    _p('squat_position_m', 'float', 16.03325, 'm',
       'Centre of the squat (the default is the crib between sleepers 30 and 31).',
       'irregularity', min=0.0, max=1e4),
    # -- solver (Eqs. 68-72) -------------------------------------------------------
    _p('time_step_s', 'float', 5e-5, 's',
       "Newmark time step dt (the paper's is 1e-6 s; docs/MODEL.md shows the peaks "
       'converged at the default).', 'solver', live=False, min=1e-7, max=1e-4),
    _p('newton_tolerance_m', 'float', 1e-11, 'm',
       'Newton-Raphson stops when no contact unknown moves by more than this.',
       'solver', live=False, min=1e-15, max=1e-6),
    _p('newton_max_iterations', 'int', 30, '',
       'Newton-Raphson iterations allowed in one step before the run fails.',
       'solver', live=False, min=1, max=1000),
    # -- output (node) -----------------------------------------------------------------
    _p('sample_rate_hz', 'float', 2000.0, 'Hz',
       'Rate of the published sensor samples, in simulated time (at most 1/dt).',
       'output', live=False, min=0.0, max=1e7, exclusive_min=True),
    _p('real_time_factor', 'float', 1.0, '',
       'Simulated seconds per wall-clock second the node holds; 0 runs as fast as '
       'possible.', 'output', min=0.0, max=1000.0),
    _p('publish_clock', 'bool', True, '', 'Publish /clock in simulated time.', 'output',
       live=False),
    _p('instrumented_sleepers', 'int_list', list(range(27, 37)), '',
       'Sleepers (1-based) whose pad force is published on track/sleepers.',
       'output', live=False, min=1, max=2001),
    # -- site (the measuring site's rail sensors) ------------------------------------
    _p('shear_bridge_cribs', 'int_list', list(range(26, 37)), '',
       'Cribs (crib k lies between sleepers k and k+1) with a shear strain bridge on the '
       "rail web at their centre, read as EI w''' of the rail (track/shear_bridges); the "
       'default flanks each instrumented sleeper.', 'site', live=False, min=1, max=2000),
    _p('rail_accelerometer_positions_m', 'float_list', [16.305, 16.57675], 'm',
       'x of each rail-foot accelerometer along the track (track/rail_accel_k, k = 1, 2, ...); '
       'the default: above sleeper 31 and at the centre of crib 31.', 'site', live=False,
       min=0.0, max=1e4),
    _p('marker_rate_hz', 'float', 5.0, 'Hz',
       'Rate, in wall time, of the MarkerArray on track/markers (the rail, the sleepers, '
       'the wheels, the contact forces) for rviz2 or Foxglove; 0 publishes none.',
       'output', min=0.0, max=30.0),
    _p('marker_exaggeration', 'float', 100.0, '',
       'Factor on the displacements that track/markers draws (the sizes are true).',
       'output', min=1.0, max=1e5),
)


def sensor_parameter_names(prefix: str, force: bool) -> Dict[str, str]:
    """Return the names of one channel kind's acquisition parameters, by what they set.

    Forces are in kN (the noise in N/sqrt(Hz)), accelerations in m/s^2.
    """
    unit = 'kn' if force else 'mps2'
    return {'range': f'{prefix}_range_{unit}',
            'noise': f"{prefix}_noise_{'n' if force else 'mps2'}_rthz",
            'gain': f'{prefix}_gain_error', 'offset': f'{prefix}_offset_{unit}',
            'bandwidth': f'{prefix}_bandwidth_hz'}


def _sensor_kind(prefix: str, what: str, force: bool, full_scale: float, noise: float,
                 gain: float, offset: float, bandwidth: float) -> Tuple[Parameter, ...]:
    """Return the five acquisition parameters of one channel kind (sensor_model daq)."""
    unit = 'kN' if force else 'm/s^2'
    noise_unit = 'N/sqrt(Hz)' if force else 'm/s^2/sqrt(Hz)'
    names = sensor_parameter_names(prefix, force)
    return (
        _p(names['range'], 'float', full_scale, unit,
           f'Full scale +- of the {what} chain: the ADC range, where it clips.', 'daq',
           live=False, min=0.0, max=1e6, exclusive_min=True),
        _p(names['noise'], 'float', noise, noise_unit,
           f'One-sided density of the white noise added to each {what} channel.', 'daq',
           live=False, min=0.0, max=1e6),
        _p(names['gain'], 'float', gain, '',
           f"Sensitivity tolerance of the {what}s: each channel's gain error is drawn "
           'from sensor_seed uniformly within +- this fraction.', 'daq', live=False,
           min=0.0, max=0.5),
        _p(names['offset'], 'float', offset, unit,
           f"Offset tolerance of the {what}s: each channel's offset is drawn uniformly "
           'within +- this.', 'daq', live=False, min=0.0, max=1e6),
        _p(names['bandwidth'], 'float', bandwidth, 'Hz',
           f'-3 dB band of the {what} itself (2nd-order low-pass); 0 is a flat response.',
           'daq', live=False, min=0.0, max=1e6),
    )


#: The measuring site: its acquisition chain (wayside.acquisition) and its report.
SITE_PARAMETERS: Tuple[Parameter, ...] = (
    _p('sensor_model', 'str', 'ideal', '',
       "'ideal': the sensor topics carry the model's exact values, picked at the sample "
       "steps; 'daq': each measured channel goes through its transducer and the "
       'acquisition chain (gain and offset errors, noise, anti-alias filter, ADC), and '
       'the force channels get a peak-hold topic.', 'daq', live=False,
       choices=('ideal', 'daq')),
    _p('sensor_seed', 'int', 7, '', "Seed of the acquisition chain's noise and of each "
       "channel's gain and offset errors.", 'daq', live=False, min=0, max=2**31 - 1),
    _p('daq_adc_bits', 'int', 16, '', "Resolution of the ADC over each chain's range.",
       'daq', live=False, min=8, max=32),
    _p('daq_antialias_order', 'int', 8, '', 'Order of the Butterworth anti-alias '
       'low-pass before decimation.', 'daq', live=False, min=1, max=16),
    _p('daq_antialias_cutoff_ratio', 'float', 0.4, '',
       'Cut-off (-3 dB) of the anti-alias low-pass as a fraction of the published '
       'sample rate (0.4: 800 Hz at 2 kHz).', 'daq', live=False, min=0.01, max=0.5),
) + _sensor_kind('load_cell', 'rail-seat load cell', True, 250.0, 2.0, 0.01, 0.5, 0.0) \
  + _sensor_kind('shear_bridge', 'shear bridge', True, 400.0, 2.0, 0.02, 0.5, 0.0) \
  + _sensor_kind('axlebox_accel', 'axlebox accelerometer', False, 4903.325, 0.01, 0.02,
                 0.0, 1000.0) \
  + _sensor_kind('rail_accel', 'rail-foot accelerometer', False, 9806.65, 0.02, 0.02, 0.0,
                 5000.0) + (
    _p('report_warn_kn', 'float', 350.0, 'kN',
       "Peak wheel load at which site/passage_report's status turns WARN (Sweden's "
       '350 kN stop limit).', 'site', min=0.0, max=1e4, exclusive_min=True),
    _p('report_error_kn', 'float', 400.0, 'kN',
       'Peak wheel load at which the status turns ERROR (the US 90 kips, 400 kN, '
       'in-service limit; 80 kips, 356 kN, is the shop limit).', 'site',
       min=0.0, max=1e4, exclusive_min=True),
)


PARAMETERS = PARAMETERS + SITE_PARAMETERS


BY_NAME: Dict[str, Parameter] = {p.name: p for p in PARAMETERS}


def defaults(vehicle_model: str = 'quarter') -> Dict[str, Any]:
    """Return a fresh dict of every parameter at its default under ``vehicle_model``."""
    values = {p.name: p.default_for(vehicle_model) for p in PARAMETERS}
    values['vehicle_model'] = vehicle_model
    return values


#: The parameters whose default depends on vehicle_model.
VEHICLE_DEFAULTS = tuple(p.name for p in PARAMETERS if p.wagon_default is not None)


#: The groups of the schema, in the order of the table.
GROUPS = tuple(dict.fromkeys(p.group for p in PARAMETERS))


#: Where the parameter table is, for the messages that refuse a name.
TABLE_HINT = 'see the parameter table in docs/PARAMETERS.md or `wheelflat-sim params`'
