# Band-limited Gaussian input, rms amplitude, drawn per trial seed: white noise kept between
# low_hz and bandwidth_hz. No content below low_hz: the ram integrates its input, and a
# low-frequency component would walk it into an end stop.
kind: random
amplitude_v: 1.0
low_hz: 0.2
bandwidth_hz: 1.0
