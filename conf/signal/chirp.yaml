# Linear chirp over the whole trial.
kind: chirp
amplitude_v: 3.0
f0_hz: 0.1
f1_hz: 2.0
