pressure_sigma_pa: 2.0e+4   # Gaussian pressure transducer noise, std (Pa)
encoder_step_m: 3.0e-5      # encoder quantisation of the ram position (m)
