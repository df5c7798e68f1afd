# The EKF with the printed tuning of Section 5, verbatim (Q, R, P0, x0 as printed, read as
# variances: the print gives them the units of a deviation). It does not work: the position estimate
# drifts away and the healthy residuals are 1e6-3e6 Pa. Kept so the leaderboard shows it.
_target_: methods.ekf.EKFDetector
name: ekf_paper
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: residual  # residual generator fed to a rule of the `decision` group
  channels: [e1, e2]  # the channels of Detections.residual
  context: [dp_sign, nis]  # context keys it provides to decision rules
  streams: true  # has stream_step / stream_state (methods.streaming.start)
  supervised: false  # trains on labelled trials
  estimates_leak: false  # reports estimated_leak_lpm
q_diag: [1.0e-10, 1.0e+2, 1.0e+2, 1.0e-3, 1.0e-2, 1.0e-10]
r_diag: [1.0e-2, 1.0e+3, 1.0e+3]
p0_diag: [1.0e+4, 1.0e+4, 1.0e+4, 1.0e+4, 1.0e+4, 1.0e+4]
x0: [0.0, 6.8e+6, 6.8e+6, 0.0, 0.0, 0.0]
v0_mps: 1.0e-3
dp_floor_pa: 1.0e+4
end_stops: false
