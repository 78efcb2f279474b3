# The default protocol's pushes with a stricter success: no fall within 10 s after the push
# (the default's 3 s is the issue's definition). The open-loop nominal gait tips over slowly: in
# cells it "survives" by 3 s it falls 3-7 s after the push ends, so 3 s flatters it; the
# stabilizer's weakest cells and `default`'s (but left: 12.2 -> 11.6 N s) hold through 10 s
# (docs/EXPERIMENTS.md, "Push trials at their phase, and the settling window"; the run:
# docs/results/settle_10s_default.json). Pushes only, about 3 minutes for three controllers on
# 2 cores.
command: [0.2, 0.0, 0.0]
push_phases: [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875]
push_directions: [forward, backward, left, right]
push_duration_s: 0.1
push_tol_ns: 0.5
push_max_ns: 40.0
push_warmup_s: 4.0
push_settle_s: 10.0
terrain_amplitudes_m: []
nominal_paths: []
nominal_commands: []
seed: 0
workers: 0
