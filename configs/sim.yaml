# Simulated walking loop (mahru_gym.sim). Unknown keys / out-of-range values are errors.
control_hz: 50.0      # reference sampling + servo command [Hz]; MuJoCo ramps the targets in between
physics_hz: 1000.0    # MuJoCo step rate, an integer multiple of control_hz [Hz]
ik_hz: 50.0           # IK + feed-forward solve rate (divides control_hz); Hermite curve between [Hz]
ik_iterations: 1      # Newton steps of the IK per solve (warm-started); raise it for ik_hz < 50
feedforward: 1        # 1: inverse-dynamics torque feed-forward of the planned motion (open loop)
native_ik: 0          # 1: the IK + feed-forward, physics and measurement compiled (python -m mahru_gym.native build first)
fall_height_m: 0.45   # episode ends if the pelvis drops below [m]
fall_tilt_rad: 0.8    # episode ends if the pelvis tilts beyond [rad]
tail_s: 1.0           # standing time simulated after the walk [s]
