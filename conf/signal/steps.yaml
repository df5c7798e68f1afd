# Square wave of +-amplitude.
kind: steps
amplitude_v: 2.0
period_s: 4.0
