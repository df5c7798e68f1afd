# Table 1 with the Stribeck velocity a = 6 m/s instead of 0.6 m/s (docs/model.md#limit-cycle):
# with a = 0.6 the friction slope d - (f_st - f_sl)/a*exp(-|v|/a) is negative below 0.99 m/s
# and the plant falls into an ~80 Hz stick-slip limit cycle; a = 6 m/s is the one change that
# removes it. Everything else is Table 1 (see paper.yaml).
name: paper_stable
area_m2: 633.0e-6
mass_kg: 10.0
x_min_m: 0.0
x_max_m: 0.606
viscous_nspm: 350.0
f_slip_n: 1100.0
f_stick_n: 2200.0
stribeck_mps: 6.0
valve_gain_mpv: 40.6e-6
wn_radps: 628.3185307179587
damping: 0.7
v1_0_m3: 21.4e-6
v2_0_m3: 21.4e-6
ps_pa: 13.79e+6
pe_pa: 0.0
beta_pa: 689.0e+6
rho_kgpm3: 847.0
cd: 0.6
w_m: 20.75e-3
