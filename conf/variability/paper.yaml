# Consecutive runs on one rig (uniform spreads, docs/model.md#within-trial-change).
x0_m: 0.01         # start position +- (m)
beta_rel: 0.01     # bulk modulus +- fraction
friction_rel: 0.02 # one factor on f_sl, f_st and d together, +- fraction
ps_rel: 0.002      # supply pressure +- fraction (initial pressures at the drawn ps/2)
