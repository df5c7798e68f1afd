# Structured residuals from the MSO sets of the actuator's structural model (methods/residual_bank/;
# results/structure.md): four flow residuals (L/min) r1, r2 (the chamber flow balances), r6 = r1 + r2
# (free of the internal leak) and r7 (the chamber the supply does not feed: free of supply_drop),
# the load force decoupled (no residual uses the ram's force balance). Its own decision: each
# residual's moving mean (plain and weighted by sign(p1 - p2)) against the trial's reference level,
# thresholded by the shared calibration at decision.target_fa_per_h, and the pattern of fired
# residuals matched to the fault signature matrix (label codes 1-7). The rule is the signature test
# (methods.residual_bank.rule.SignatureTest) built from the decision group's calibration keys
# (warmup_s, reference_s, target_fa_per_h, hold_s, tail), whichever rule the group names.
_target_: methods.residual_bank.ResidualBankDetector
name: residual_bank
tags:  # what it provides, read without importing it (tests/methods/test_tags.py)
  kind: scorer  # decides on its own statistic
  channels: [r1, r2, r6, r7]  # the channels of Detections.residual
  context: []  # context keys it provides to decision rules
  streams: true  # has stream_step / stream_state (methods.streaming.start)
  supervised: false  # trains on labelled trials
  estimates_leak: false  # reports estimated_leak_lpm
# filter_hz: bandwidth of the causal filtered derivative s/(tau s + 1), tau = 1/(2 pi filter_hz), of
# the measured position and pressures (Hz): twenty times the 0.5 Hz test signal, so the balances
# follow the motion, and a sixth of the spool's 100 Hz. The test's moving mean averages far more
# than the filter, so its value matters little for the decision (not tuned).
filter_hz: 10.0
# window_s: the test's moving mean (s), that of the paper's rule (conf/decision/ma.yaml): two
# cycles of the 0.5 Hz sine, so each stroke weighs equally in the mean.
window_s: 4.0
# decoupling_rel: a residual whose change of mean is below this share of the largest residual change
# counts as quiet when the fired pattern is matched to the signature matrix. A decoupled residual is
# decoupled only to the model's accuracy: a trial's bulk modulus and supply pressure differ from the
# nominal ones by up to 1 % and 0.2 % (variability=paper; 5 % and 1 % under rig), which leaves a
# decoupled residual a few per cent of the coupled ones; the weakest coupled response is half the
# strongest (r7 sees a chamber fault on one stroke only). 0.1 lies between (reasoned, not tuned).
decoupling_rel: 0.1
# min_change_lpm: the smallest change of a residual's mean (L/min) that may alarm, whatever the
# calibration gives; 0 leaves the thresholds to the calibration alone (on the paper's conditions
# they lie near 1e-3 L/min, a thousandth of Table 2's low external leak flow).
# Tried after the fact, not a default (20 + 20 trials per job, calibration_conditions=nominal):
# off, load=spring false-alarms on 6 of 20 healthy trials (the ram's mean position settles for
# ~15 s under the spring, past the reference window) and drift=thermal on 20 of 20 (the 1 % supply
# and 5 % bulk-modulus drift is a slow supply_drop to these residuals); at 0.05 the spring's
# healthy trials are clean and the faults still isolated, drift=thermal still alarms on every
# healthy trial (from ~31 s), and bias_x's onset impulse (~0.005 L/min) is no longer detected.
min_change_lpm: 0.0
# envelope_supply_rel, envelope_beta_rel: bounds on the relative errors of the nominal supply
# pressure and bulk modulus (constant or drifting) that the test tolerates: each channel's change
# is taken less the largest change such errors can make at the current operating point (to
# first order; methods/residual_bank/kernel.py, test_sample), the thresholds calibrated without
# it. The default is the rig's spread (conf/variability/rig.yaml: 1 % and 5 %), reasoned, not
# tuned: with it the spring, the random force, the closed loop and the thermal drift leave the
# verified false-alarm rate within 1 per hour (results/calibration_conditions.md); without it
# (0 and 0) the spring gives about 130 per hour and the drift 120. Its cost: r1, r2 and r6 no
# longer see a change below the supply term's bound (about 0.1 L/min at the 3 V sine), so small
# leaks are seen by r7 alone, and a position offset's onset impulse (about 0.005 L/min) is not
# seen at all (bias_x is isolated only with the envelope off).
envelope_supply_rel: 0.01
envelope_beta_rel: 0.05
