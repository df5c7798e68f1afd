# A position loop closed on the MEASURED (encoder-quantised) ram position at the sample rate:
# u = clip(kp e + ki int(e) dt, +-u_limit_v), e = reference - x_m; the integral is frozen while
# saturated (anti-windup). The detectors see the controller's output as u_v; `signal` is unused.
kind: position
kp_vpm: 200.0            # V/m; with no load the loop bandwidth is kp * k_v (k_v ~ 0.10 m/(s V))
ki_vpms: 0.0             # V/(m s); > 0 for PI
u_limit_v: 10.0          # servo amplifier saturation (V)
reference: sine          # sine | steps | random (metres about center_m)
amplitude_m: 0.05        # sine/steps amplitude, random rms (m)
frequency_hz: 0.5        # sine
period_s: 8.0            # steps: +amplitude for the first half of each period, -amplitude after
bandwidth_hz: 0.5        # random: Butterworth low-pass of white noise (trial's fourth stream)
center_m: null           # null: the scenario's x0_m (the start position)
