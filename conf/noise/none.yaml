pressure_sigma_pa: 0.0
encoder_step_m: 0.0
