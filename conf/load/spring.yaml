# A spring with preload on the ram, unknown to the detectors: F = -k (x - x0) - F0 (N).
# A number, or [lo, hi]: drawn per trial (uniform) from the trial's fourth seed stream.
kind: spring
stiffness_npm: 2.0e4     # k (N/m)
preload_n: 500.0         # F0 (N), pushing towards x_min when > 0
x0_m: null               # spring origin (m); null: the scenario's x0_m
