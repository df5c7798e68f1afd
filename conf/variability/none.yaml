# Trials differ only in their sensor noise.
x0_m: 0.0
beta_rel: 0.0
friction_rel: 0.0
ps_rel: 0.0
