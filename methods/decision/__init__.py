"""The shared decision layer: windows, threshold calibration, isolation and the rules.

A residual method hands its pressure residuals ``residual (k, n, c)`` (Pa; channel 0 is the
chamber-1 residual e1, channel 1 the chamber-2 residual e2) and the sample times ``t_s (n,)``
(s, uniform) to a decision rule, which turns them into raw alarms and isolated fault kinds; a
method that decides for itself hands its own score to a score rule (`ScoreThreshold`,
`ZScore`). As in TimeEval's thresholding strategies each rule is a small class apart from the
scorer that feeds it, one module per rule:

- `windows`: sample counts, each trial's reference window and the monitored part
  (`monitor_windows`), causal moving means;
- `calibration`: the one threshold calibration (maxima of the held statistic over the
  monitored window -> a threshold at ``target_fa_per_h``, empirical or an extreme-value tail);
  `excursions`: each trial's counted runs at every threshold; `gev`: the GEV tail's
  maximum-likelihood fit (scipy's, to the last bit, without its per-call overhead);
- `isolation`: the ratio, paper and signed isolation rules;
- `base`: `DecisionRule` (keywords, state, calibration, the stream interface),
  `DecisionOutput`, `CONTEXT`;
- `ma` (`MovingAverage`, ``decision=ma``, the paper's rule), and on the signed channels
  (`signed`: [e1, e2, e1 sgn, e2 sgn] in reference units) `cusum` (`Cusum`), `glr` (`GLR`),
  `chi2` (`Chi2`); `score` (`ScoreThreshold`, `ZScore`).

Each rule's batch kernel and its stream step (``stream_step``, see `base`) loop over the same
per-sample function in the rule's module. `RULES` maps the ``decision`` config group's names to
the rule classes.
"""
from methods.decision.base import CONTEXT, STREAM_BUFFER_FULL, DecisionOutput, DecisionRule
from methods.decision.calibration import (CALIBRATION_METHODS, MIN_EXCEEDANCES, TAILS,
                                              Threshold, calibrate_threshold,
                                              first_counted_start, held_minimum, held_peak,
                                              threshold_at_rate, trial_alarm_probability,
                                              votes_from)
from methods.decision.chi2 import Chi2
from methods.decision.cusum import Cusum, cusum_statistic
from methods.decision.excursions import EXCURSIONS_PER_TRIAL, Excursions, held_excursions
from methods.decision.glr import GLR, glr_matrices, glr_statistic
from methods.decision.isolation import (EXTERNAL_1, EXTERNAL_2, HEALTHY, INTERNAL,
                                            NO_DECISION, isolate_paper, isolate_ratio,
                                            isolate_signed, signed_evidence)
from methods.decision.ma import ISOLATION_RULES, MovingAverage
from methods.decision.score import ScoreThreshold, ZScore
from methods.decision.signed import (SIGNED_CHANNELS, SIGNED_ISOLATION_RULES, SignedRule,
                                         reference_normalise, signed_channels)
from methods.decision.windows import (MonitorWindows, monitor_windows, moving_average,
                                          reference_level, sample_period, samples_in,
                                      held_samples)

__all__ = ["CALIBRATION_METHODS", "CONTEXT", "Chi2", "Cusum", "DecisionOutput", "DecisionRule",
           "EXCURSIONS_PER_TRIAL", "EXTERNAL_1", "EXTERNAL_2", "Excursions", "GLR", "HEALTHY", "INTERNAL", "ISOLATION_RULES",
           "MIN_EXCEEDANCES", "MonitorWindows", "MovingAverage", "NO_DECISION", "RULES",
           "SIGNED_CHANNELS", "SIGNED_ISOLATION_RULES", "STREAM_BUFFER_FULL", "ScoreThreshold",
           "SignedRule", "TAILS", "Threshold", "ZScore", "calibrate_threshold",
           "cusum_statistic", "first_counted_start", "glr_matrices", "glr_statistic", "held_excursions", "held_minimum", "held_peak",
           "isolate_paper", "isolate_ratio", "isolate_signed", "monitor_windows",
           "moving_average", "reference_level", "reference_normalise", "sample_period",
           "samples_in", "held_samples", "signed_channels", "signed_evidence", "threshold_at_rate",
           "trial_alarm_probability", "votes_from"]

RULES = {cls.name: cls for cls in (MovingAverage, Cusum, GLR, Chi2)}
