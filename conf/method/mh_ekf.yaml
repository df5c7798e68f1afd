# A bank of eight augmented EKFs, one per hypothesis (none, the three leaks, the two pressure
# biases, the position bias, a supply drop; methods/mh_ekf/): each is the working EKF
# (conf/method/ekf.yaml: tuning B, end stops modelled) plus an unknown load force on the ram
# (a random walk) and, but for none, its fault's parameter (a random walk from 0, kept >= 0).
# It decides with its own rule: the log-likelihood of each filter's innovations over an
# exponentially forgetting window (forget_s), the score the best fault hypothesis' log-likelihood
# ratio against none, alarmed above a threshold calibrated on the healthy calibration trials to
# decision.target_fa_per_h (methods.mh_ekf.rule.LikelihoodRatioScore, built from the decision
# group's calibration keys whichever rule the group names), isolated as the best hypothesis.
_target_: methods.mh_ekf.MHEKFDetector
name: mh_ekf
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
load_q: 25.0        # load force random-walk variance per step (N^2): 5 N per ms, 160 N per sqrt(s)
load_p0: 1.0e+6     # its initial variance (N^2): sd 1 kN
# per fault parameter, in the order external_1, external_2, internal ((m^3/(s Pa))^2),
# bias_p1, bias_p2 (Pa^2), bias_x (m^2), supply_drop (1):
# (chosen on dev-split trials: a bias_p random walk of 316 Pa per ms reaches a 2e5 Pa offset
# within seconds; bias_x's is kept small, since x and a position offset are told apart only
# through the chamber volumes, and a loose b_x lets the filter drift along that direction)
fault_q: [1.0e-29, 1.0e-29, 1.0e-29, 1.0e+5, 1.0e+5, 1.0e-14, 1.0e-8]   # random-walk variance per step
fault_p0: [4.0e-24, 4.0e-24, 4.0e-24, 1.0e+11, 1.0e+11, 1.0e-10, 1.0e-2] # initial variance
forget_s: 5.0       # time constant of the log-likelihoods' forgetting (s)
# the innovations' likelihood: a Student t with nu degrees of freedom (0: Gaussian). With the
# Gaussian, the few gross innovations at each stick-slip reversal (the model's friction misfit)
# hand any filter with one more free parameter a healthy log-likelihood ratio of several hundred;
# the t's heavy tail bounds each sample's share (dev-split healthy peaks ~50 instead of ~600)
nu: 4.0
# the score thresholded is asinh(g / score_scale), g the likelihood ratio: linear below the scale,
# logarithmic above; the scale is the order of a healthy 40 s trial's peak g (dev split: 0-50)
score_scale: 10.0
# the calibration's extreme-value law where it extrapolates (null: the decision group's): the
# score turns a power-law tail of g into an exponential one, Gumbel's domain (a GEV fitted to
# such maxima, a cluster near 0 and a few large ones, takes wild shapes)
tail: gumbel
v0_mps: 1.0e-3
dp_floor_pa: 1.0e+4
end_stops: true
