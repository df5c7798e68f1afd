# the supply pressure falls by the fraction drop_rel from onset (not a leak; label code 7), e.g. a
# failing pump or relief valve
kind: supply_drop
drop_rel: 0.1            # fraction of ps, 0 <= drop_rel < 1
onset_s: 18.0            # s, or a range [lo, hi] each trial draws its onset from (as for a leak)
profile: step            # step | ramp (ps falls linearly over ramp_s)
ramp_s: 10.0
