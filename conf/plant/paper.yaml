# Table 1 of An & Sepehri (2005), verbatim, in SI units.
# wn_radps: Table 1 prints 100 Hz; the model takes rad/s (docs/model.md#corr-wn).
# cd: printed "C_v" in Table 1; it is the valve discharge coefficient of Eq. 1.
name: paper
area_m2: 633.0e-6
mass_kg: 10.0
x_min_m: 0.0
x_max_m: 0.606
viscous_nspm: 350.0
f_slip_n: 1100.0
f_stick_n: 2200.0
stribeck_mps: 0.6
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
