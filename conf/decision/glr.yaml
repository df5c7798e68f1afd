# Generalised likelihood ratio test (methods.decision.GLR) for a mean change of unknown size and
# start in the four channels e1, e2, e_i * sign(p1 - p2) (each in its trial's reference stds),
# with the healthy covariance of the channels' window means learned on the calibration trials.
# Threshold calibrated on the healthy calibration trials to target_fa_per_h, as every rule's.
_target_: methods.decision.GLR
window_s: 2.0            # longest change window (s): changes that began up to 2 s ago
grid_s: 0.1              # change starts on a grid every 0.1 s back from now (20 lengths)
covariance: per_length   # per_length: each window length its own healthy covariance (the
                         # residual is not white) | per_sample: the textbook Sigma / n
warmup_s: 4.0            # no alarm before
reference_s: [4.0, 10.0] # each trial's mean and std of every channel are taken here
target_fa_per_h: 1.0     # false alarms per hour of healthy operation
isolation: signed        # signed (on the estimated mean change) | ratio (as ma's default)
isolation_ratio: 3.0     # ratio rule only: external i when chamber i's change > ratio x the other's
mean_window_s: 4.0       # window (s) of the channel means that size the leak (and the ratio rule)
hold_s: ${metrics.hold_s}
tail: gev               # the extreme-value law fitted where the target lies beyond the calibration sample: gev (its shape fitted, so a heavy tail is followed) | gumbel (shape 0: anti-conservative on heavy tails)
# what the rule needs from a method beyond its residuals (methods.decision.CONTEXT); the
# registry's method x rule pairs are the methods whose tags.context provides it
tags:
  needs: [dp_sign]
