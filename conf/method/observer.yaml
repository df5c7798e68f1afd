# A constant-gain nonlinear observer (methods/observer/): the EKF's Euler model of Eq. 7-8 with
# output injection x+ = x- + K (z - H x-), K the steady-state Kalman gain (control.dlqe) of the
# plant linearised at linear_kf's operating point and discretised with c2d(zoh). The same model
# and the same weights as the EKF, with its gain frozen. Residuals: a-priori innovations of
# p1, p2 (Pa). State order [xsp, p1, p2, x, v, xsp'] (the EKF's); SI.
_target_: methods.observer.ObserverDetector
name: observer
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: residual  # residual generator fed to a rule of the `decision` group
  channels: [e1, e2]  # the channels of Detections.residual
  context: [dp_sign]  # context keys it provides to decision rules
  streams: true  # has stream_step / stream_state (methods.streaming.start)
  supervised: false  # trains on labelled trials
  estimates_leak: false  # reports estimated_leak_lpm
# q_diag, r_diag: the design weights of dlqe, the EKF's tuning B and sensor variances
# (conf/method/ekf.yaml): pressure process noise 1e9 Pa^2 isolates external leaks (only the leaking chamber's
# innovation rises).
# Alternatives tried (50 calibration, 10 evaluation trials; margin = peak statistic over the
# threshold): velocity 1e-5 instead of 1e-4 cuts the margins 4x (14 -> 3.3 for external_1 low);
# pressures 3e8 cut the internal leak's margin by 40%; 3e9 raises them by 10-35%, but 1e9 keeps
# the comparison with the EKF exact (only the gain differs).
q_diag: [1.0e-14, 1.0e+9, 1.0e+9, 1.0e-10, 1.0e-4, 1.0e-8]
r_diag: [1.0e-10, 4.0e+8, 4.0e+8]
# x0: the plant starts at rest (spool and velocities 0); null: x, p1, p2 from the first sample.
x0: [0.0, null, null, null, 0.0, 0.0]
# x_op_m, u_op_v, v_smooth_mps: the design's operating point, as conf/method/linear_kf.yaml
# (mid-stroke; spool at k_sp * 6/pi V, the mean |u| of the 3 V sine; friction sign smoothing).
x_op_m: 0.303
u_op_v: 1.9099
v_smooth_mps: 1.0e-3
# v0_mps: the stick window of Eq. 8 in the model, as the EKF's.
v0_mps: 1.0e-3
# end_stops: project predictions onto the stroke, as the EKF's (the high external leaks drive
# the ram onto a stop).
end_stops: true
