# The oil warms within the trial: bulk modulus and supply pressure drift linearly from the trial's
# drawn values, beta(t) = beta (1 + beta_rel_per_s t), ps(t) = ps (1 + ps_rel_per_s t).
kind: thermal
beta_rel_per_s: -1.25e-3 # 1/s: -5 % over 40 s
ps_rel_per_s: -2.5e-4    # 1/s: -1 % over 40 s
