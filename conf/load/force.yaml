# A band-limited random force on the ram, unknown to the detectors: Gaussian white noise through
# a 4th-order Butterworth low-pass (zero phase), scaled to force_rms_n; drawn from the trial's
# fourth seed stream, so trial i sees the same force whatever its fault.
kind: force
force_rms_n: 300.0       # rms (N); a number or [lo, hi] (drawn per trial)
bandwidth_hz: 1.0
