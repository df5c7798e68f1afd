# The paper's test: 40 s at 1 kHz, starting at rest mid-stroke (docs/model.md#stroke-and-phase).
duration_s: 40.0
sample_rate_hz: 1000.0
# Largest RK4 sub-step of the truth model (s). Stick/slip switches, end-stop contacts and leak
# onsets are located inside the sub-step, which is what sets the accuracy (docs/model.md#integrator-accuracy); see
# `python -m benchmark.perf` for the error of each sub-step against solve_ivp.
substep_s: 2.5e-4
x0_m: 0.21
