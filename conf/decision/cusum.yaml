# Two-sided CUSUM (methods.decision.Cusum) on the pressure residuals e1, e2 and on the
# sign-corrected residuals e_i * sign(p1 - p2) (sign of the measured pressures), each channel
# in units of its own trial's reference window (mean and std over reference_s). The alarm
# statistic is the largest of the eight one-sided CUSUMs; its threshold is calibrated on the
# healthy calibration trials to target_fa_per_h, as every rule's.
_target_: methods.decision.Cusum
drift: 0.02              # per-sample allowance (reference stds): S+ = max(0, S+ + z - drift)
warmup_s: 4.0            # no alarm before
reference_s: [4.0, 10.0] # each trial's mean and std of every channel are taken here; the
                         # CUSUMs start at the end of it (alarms from max(warmup, 10 s))
target_fa_per_h: 1.0     # false alarms per hour of healthy operation
isolation: signed        # signed (on the directional CUSUMs) | ratio (as ma's default)
isolation_ratio: 3.0     # ratio rule only: external i when chamber i's change > ratio x the other's
mean_window_s: 4.0       # window (s) of the channel means that size the leak (and the ratio rule)
hold_s: ${metrics.hold_s}
tail: gev               # the extreme-value law fitted where the target lies beyond the calibration sample: gev (its shape fitted, so a heavy tail is followed) | gumbel (shape 0: anti-conservative on heavy tails)
# what the rule needs from a method beyond its residuals (methods.decision.CONTEXT); the
# registry's method x rule pairs are the methods whose tags.context provides it
tags:
  needs: [dp_sign]
