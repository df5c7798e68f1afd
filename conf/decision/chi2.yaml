# Windowed chi-square test (methods.decision.Chi2) of the filter's normalised innovation squared
# e^T S^-1 e (S: the filter's own innovation covariance). Only for methods that give it (the EKF);
# others refuse it with a config error. Threshold calibrated on the healthy calibration trials to
# target_fa_per_h, as every rule's; the kind from the signed rule on the residual means.
_target_: methods.decision.Chi2
window_s: 1.0            # NIS moving-average window (s)
relative: true           # subtract each trial's own reference level of the windowed NIS
warmup_s: 4.0            # no alarm before
reference_s: [4.0, 10.0] # each trial's reference level and channel means/stds are taken here
target_fa_per_h: 1.0     # false alarms per hour of healthy operation
isolation: signed        # signed (on the channel means over mean_window_s) | ratio
isolation_ratio: 3.0     # ratio rule only: external i when chamber i's change > ratio x the other's
mean_window_s: 4.0       # window (s) of the channel means that isolate and size the leak
hold_s: ${metrics.hold_s}
tail: gev               # the extreme-value law fitted where the target lies beyond the calibration sample: gev (its shape fitted, so a heavy tail is followed) | gumbel (shape 0: anti-conservative on heavy tails)
# what the rule needs from a method beyond its residuals (methods.decision.CONTEXT); the
# registry's method x rule pairs are the methods whose tags.context provides it
tags:
  needs: [dp_sign, nis]
