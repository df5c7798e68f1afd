# The benchmark's working EKF (PAPER_NOTES section 2 and findings 6, 7, 11, 13, 16).
# Deviations from the printed tuning, each needed for the filter to work (finding 6):
#  - r_diag: the print's 1e-2 m^2 for the encoder ignores a 0.03 mm encoder and 1e3 Pa^2 trusts
#    the transducers to 32 Pa; here R is the sensors' real variance: (1e-5 m)^2 and (2e4 Pa)^2.
#  - p0_diag: the print's 1e4 on every state is 1e4 m^2 on the spool and 1e4 Pa^2 on pressures;
#    here each state gets a variance on its own scale.
#  - x0: the print starts the ram at 0 m; the working filter starts at the first measured
#    position (null) and at ps/2 in both chambers.
#  - q_diag: tuning B of finding 7: pressure process noise 1e9 Pa^2 lets the filter track an
#    unmodelled flow in the leaking chamber's pressure instead of explaining it through the
#    velocity, so only the leaking chamber's innovation rises (what isolates an external leak).
#  - end_stops: true. The high external leaks drive the open-loop ram onto an end stop
#    (finding 13); the paper's EKF has no stops, and without them its position runs past the
#    stroke and the residuals there measure contact, not the leak.
_target_: methods.ekf.EKFDetector
name: ekf
q_diag: [1.0e-14, 1.0e+9, 1.0e+9, 1.0e-10, 1.0e-4, 1.0e-8]
r_diag: [1.0e-10, 4.0e+8, 4.0e+8]
p0_diag: [1.0e-8, 1.0e+12, 1.0e+12, 1.0e-4, 1.0e-2, 1.0e-4]
x0: [0.0, 6.895e+6, 6.895e+6, null, 0.0, 0.0]
v0_mps: 1.0e-3
dp_floor_pa: 1.0e+4
end_stops: true
tags:
  kind: residual
  channels: [e1, e2]
  context: [dp_sign, nis]
  streams: true
  supervised: false
  estimates_leak: false
