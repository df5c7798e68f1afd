# the position sensor reads offset_m high from onset (not a leak; label code 6): the measured x is
# offset, the ram is where it was (under control=position the loop acts on the biased reading)
kind: bias_x
offset_m: 5.0e-4         # m, >= 0
onset_s: 18.0            # s, or a range [lo, hi] each trial draws its onset from (as for a leak)
profile: step            # step | ramp (the offset grows linearly over ramp_s)
ramp_s: 10.0
