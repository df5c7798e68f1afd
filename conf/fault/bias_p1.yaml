# chamber 1's pressure transducer reads offset_pa high from onset (not a leak; label code 4):
# the measured p1 is offset, the true pressure is unchanged
kind: bias_p1
offset_pa: 2.0e5         # Pa, >= 0
onset_s: 18.0            # s, or a range [lo, hi] each trial draws its onset from (as for a leak)
profile: step            # step | ramp (the offset grows linearly over ramp_s)
ramp_s: 10.0
