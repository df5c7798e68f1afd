# Linear chirp over the whole trial, from the paper's 0.5 Hz up to 2 Hz at its 3 V. Not lower:
# the ram's excursion grows as 1/f, and a 3 V half-cycle at 0.1 Hz would move it 0.9 m, past
# its 0.606 m stroke (an end stop at 2.2 s in every trial).
kind: chirp
amplitude_v: 3.0
f0_hz: 0.5
f1_hz: 2.0
