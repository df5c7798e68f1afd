# A linear Kalman filter on the actuator linearised with python-control (methods/linear_kf/):
# control.linearize of the nonlinear plant of Eq. 1-6 at steady motion with the spool at its mean
# opening, then control.c2d(zoh) at the sample time, plus a random-walk force state fd that takes
# up the friction a linear model cannot hold. Residuals: a-priori innovations of p1, p2 (Pa).
# State order [xsp, xsp', p1, p2, x, v, fd]; SI variances, per step of 1 ms.
_target_: methods.linear_kf.LinearKFDetector
name: linear_kf
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: residual  # residual generator fed to a rule of the `decision` group
  channels: [e1, e2]  # the channels of Detections.residual
  context: [dp_sign, nis]  # context keys it provides to decision rules
  streams: true  # has stream_step / stream_state (methods.streaming.start)
  supervised: false  # trains on labelled trials
  estimates_leak: false  # reports estimated_leak_lpm
# q_diag: process noise.
#   xsp 1e-14 m^2, xsp' 1e-8 (m/s)^2, x 1e-10 m^2: the EKF's values (conf/method/ekf.yaml).
#   p1, p2 1e9 Pa^2: the EKF's tuning B; here too it is what isolates:
#     with 1e8 an external_1 leak raises both chambers (2.9e4 / 1.6e4 Pa on 10 trials), with
#     1e9 only chamber 1 (1.6e4 / 0.2e4 Pa); 1e10 isolates too but raises the healthy level.
#   v 1e-5 (m/s)^2: 1e-3..1e-5 differ little; 1e-5 gave the largest alarm margins.
#   fd 1e3 N^2 (32 N per step): fast enough to follow the friction's reversal (about 2 x 2.2 kN
#     at each stroke end) within a fraction of a second; 1e2 raises the healthy innovations
#     (3.9e4 against 3.0e4 Pa), 1e4-1e5 shrink the leak's change (external_1 low: peak
#     statistic over the threshold 9 and 6 against 13; 50 calibration, 10 evaluation trials).
q_diag: [1.0e-14, 1.0e-8, 1.0e+9, 1.0e+9, 1.0e-10, 1.0e-5, 1.0e+3]
# r_diag: the sensors' variances [x, p1, p2]: (1e-5 m)^2 (a 0.03 mm encoder step, about its
# quantisation std 0.9e-5 m) and (2e4 Pa)^2 (conf/noise/default.yaml), as the EKF.
r_diag: [1.0e-10, 4.0e+8, 4.0e+8]
# p0_diag: initial covariance; the EKF's values for the six plant states, and (3.2 kN)^2 for fd
# (the filter starts at fd = 0, the friction is of the order of f_st = 2.2 kN).
p0_diag: [1.0e-8, 1.0e-4, 1.0e+12, 1.0e+12, 1.0e-4, 1.0e-2, 1.0e+7]
# x_op_m: mid-stroke (x_max/2 = 0.303 m), where V1 = V2; the default trials work at 0.21-0.38 m.
x_op_m: 0.303
# u_op_v: 6/pi = 1.9099 V, the mean |u| of the 3 V sine: spool opening k_sp*u_op = 7.75e-5 m,
# at which Kc = 8.9e-12 m^3/(s Pa) (Kq = 1.589 m^2/s at ps/2; v_op = Kq*xsp_op/A = 0.195 m/s).
u_op_v: 1.9099
# v_smooth_mps: tanh(v/v_s) smooths the friction's sign in the nonlinear model; 1e-3 m/s is the
# EKF's stick window v0. At v_op it is saturated, so the linearisation does not depend on it.
v_smooth_mps: 1.0e-3
