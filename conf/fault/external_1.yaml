# external leakage from chamber 1 to tank: q = k (p1 - pe)
kind: external_1
coefficient: null        # m^3/(s Pa); null: take Table 2's coefficient for `level`
level: low               # low | high (Table 2), used when coefficient is null
levels:                  # Table 2 of An & Sepehri (2005), m^3/(s Pa)
  low: 1.589e-12
  high: 3.334e-12
onset_s: 18.0            # s (the paper's), or a range [lo, hi] each trial draws its onset from
profile: step            # step | ramp (an incipient leak growing over ramp_s)
ramp_s: 10.0
law: laminar             # laminar (the paper's) | orifice (q ~ sqrt(dp), same flow at orifice_dp_pa)
orifice_dp_pa: null      # null: ps/2 of the nominal plant
