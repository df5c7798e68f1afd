# The benchmark's working EKF: the paper's filter (Eq. 7-14, corrected) with a tuning that works.
# Deviations from the printed tuning, each needed for the filter to work (with the printed one the
# position estimate drifts away and the healthy residuals are 1e6-3e6 Pa: ekf_paper.yaml):
#  - r_diag: the print's 1e-2 m^2 for the encoder ignores a 0.03 mm encoder and 1e3 Pa^2 trusts
#    the transducers to 32 Pa; here R is the sensors' real variance: (1e-5 m)^2 and (2e4 Pa)^2.
#  - p0_diag: the print's 1e4 on every state is 1e4 m^2 on the spool and 1e4 Pa^2 on pressures;
#    here each state gets a variance on its own scale.
#  - x0: the print starts the ram at 0 m; the working filter starts at the first measured
#    position (null) and at ps/2 in both chambers.
#  - q_diag: tuning B: pressure process noise 1e9 Pa^2 lets the filter track an
#    unmodelled flow in the leaking chamber's pressure instead of explaining it through the
#    velocity, so only the leaking chamber's innovation rises (what isolates an external leak).
#  - end_stops: true. The high external leaks drive the open-loop ram onto an end stop;
#    the paper's EKF has no stops, and without them its position runs past the
#    stroke and the residuals there measure contact, not the leak.
_target_: methods.ekf.EKFDetector
name: ekf
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: residual  # residual generator fed to a rule of the `decision` group
  channels: [e1, e2]  # the channels of Detections.residual
  context: [dp_sign, nis]  # context keys it provides to decision rules
  streams: true  # has stream_step / stream_state (methods.streaming.start)
  supervised: false  # trains on labelled trials
  estimates_leak: false  # reports estimated_leak_lpm
q_diag: [1.0e-14, 1.0e+9, 1.0e+9, 1.0e-10, 1.0e-4, 1.0e-8]
r_diag: [1.0e-10, 4.0e+8, 4.0e+8]
p0_diag: [1.0e-8, 1.0e+12, 1.0e+12, 1.0e-4, 1.0e-2, 1.0e-4]
x0: [0.0, 6.895e+6, 6.895e+6, null, 0.0, 0.0]
v0_mps: 1.0e-3
dp_floor_pa: 1.0e+4
end_stops: true
