# The working EKF (conf/method/ekf.yaml: tuning B, end stops modelled) with the three laminar
# leak coefficients k_el1, k_el2, k_i as random-walk states, estimated online from the same
# three measurements (methods/ekf_aug/). It is its own decision rule:
# it alarms when a coefficient's z-score k_hat / sqrt(P) passes a threshold calibrated on the
# healthy calibration trials to decision.target_fa_per_h, and isolates by which coefficient it is.
# It takes no `decision` rule; the decision group's warm-up, reference window and target rate
# keep its monitored time and false-alarm rate the same as the residual methods'.
_target_: methods.ekf_aug.EKFAugDetector
name: ekf_aug
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: scorer  # decides on its own score
  channels: [e1, e2]  # the channels of Detections.residual
  context: []  # context keys it provides to decision rules
  streams: true  # has stream_step / stream_state (methods.streaming.start)
  supervised: false  # trains on labelled trials
  estimates_leak: true  # reports estimated_leak_lpm
q_diag: [1.0e-14, 1.0e+9, 1.0e+9, 1.0e-10, 1.0e-4, 1.0e-8]  # as ekf.yaml (SI)
r_diag: [1.0e-10, 4.0e+8, 4.0e+8]                            # as ekf.yaml (SI)
p0_diag: [1.0e-8, 1.0e+12, 1.0e+12, 1.0e-4, 1.0e-2, 1.0e-4]  # as ekf.yaml (SI)
x0: [0.0, 6.895e+6, 6.895e+6, null, 0.0, 0.0]                # as ekf.yaml (null: first measurement)
leak_q: [1.0e-5, 1.0e-5, 1.0e-5]   # random-walk variance per step of k_el1, k_el2, k_i, in (1e-12 m^3/(s Pa))^2
leak_p0: [4.0, 4.0, 4.0]           # their initial variances, same unit (sd 2e-12: above Table 2's low levels)
leak_x0: [0.0, 0.0, 0.0]           # their initial values (1e-12 m^3/(s Pa)): no leak
v0_mps: 1.0e-3
dp_floor_pa: 1.0e+4
end_stops: true
warmup_s: ${decision.warmup_s}         # no alarm before max(warmup_s, reference end)
reference_s: ${decision.reference_s}   # only sets the monitored time (the filter has no reference)
target_fa_per_h: ${decision.target_fa_per_h}
hold_s: ${metrics.hold_s}
tail: gumbel                           # calibrate_threshold's tail (gumbel: conservative; gev)
