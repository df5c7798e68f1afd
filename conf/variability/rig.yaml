# Different days and rigs (uniform spreads, docs/model.md#within-trial-change).
x0_m: 0.02
beta_rel: 0.05
friction_rel: 0.10
ps_rel: 0.01
