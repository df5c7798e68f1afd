# The paper's input: 3 V, 0.5 Hz, from rest.
kind: sine
amplitude_v: 3.0
frequency_hz: 0.5
phase_rad: 0.0
