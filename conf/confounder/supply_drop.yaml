# A supply pressure drop (not a leak; label code 5), with fault=none: from onset_s, ps falls by
# the fraction drop_rel (a step), e.g. a failing pump or relief valve.
kind: supply_drop
onset_s: null            # s; null: fault.onset_s if set (the middle of a range), else 18.0
drop_rel: 0.1
