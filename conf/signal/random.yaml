# Band-limited Gaussian input (Butterworth low-pass), rms amplitude, drawn per trial seed.
kind: random
amplitude_v: 2.0
bandwidth_hz: 1.0
