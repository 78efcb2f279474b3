# Walking layer: the pattern generator's gait and the footstep limits.
# Units: m, s, m/s, rad. Unknown keys and out-of-range values are errors (ConfigError), and so
# are gait and limits that contradict each other (see WalkingConfig).
gait:
  com_height: 0.65            # z_c, CoM height above the ZMP plane [m]
  ssp_duration: 0.8           # single support Ts [s]
  dsp_duration: 0.2           # interior double support Td [s]
  first_dsp_duration: 1.0     # lengthened first DSP, paper range 0.6-2.0 [s]
  last_dsp_duration: 1.0      # lengthened last DSP, paper range 0.6-2.0 [s]
  zmp_slope: 0.0              # heel-to-toe ZMP speed in single support [m/s]
  ssp_weight: 100.0           # WLS weight of SSPs (paper: 100 x DSP)
  dsp_weight: 1.0             # WLS weight of DSPs
  equal_waypoint_fix_duration: 1.0  # T_fix of the >=3 equal way-point remedy [s]; 0 = off
  step_width: 0.18            # nominal lateral distance of the sole centres [m]
  swing_height: 0.05          # swing-foot apex [m], in [0.01, 0.15] (an unlifted foot scuffs)
  swing_horizontal_delay: 0.1 # fraction of SSP at each end with vertical-only swing motion
  gravity: 9.81               # [m/s^2]
limits:
  max_step_forward: 0.30      # [m], stance-foot frame
  max_step_backward: 0.20     # [m]
  max_side_step: 0.15         # lateral distance beyond the nominal width [m]
  min_step_width: 0.14        # [m]
  max_turn: 0.40              # [rad] per step
  foot_length: 0.22           # sole [m] (matches mahru_gym/robot/assets/mahru_r.xml)
  foot_width: 0.12            # sole [m]
  min_foot_clearance: 0.01    # gap between sole rectangles [m]
  max_step_height: 0.15       # |z of a landing - z of the stance foot| [m]
