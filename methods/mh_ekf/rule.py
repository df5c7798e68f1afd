"""The bank's own rule: a calibrated threshold on its likelihood-ratio score, with a stream.

`LikelihoodRatioScore` is `methods.decision.ScoreThreshold` (the calibration every rule uses:
held score -> excursions over the monitored window -> a threshold at target_fa_per_h) on the
score g(t) = max_h g_h(t) the bank computes (`methods.mh_ekf.kernel`), with the isolated kind
argmax_h g_h(t) at alarmed samples. Its stream step reads the score and the kind the bank's
stream step leaves in its state, so the stream decides on the same float64 numbers as the batch.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from methods.decision import ScoreThreshold

__all__ = ["LikelihoodRatioScore", "lr_stream_step", "N_STATISTIC"]

# the stream's state: threshold, first monitored time, where the bank leaves score, kind, g_1..7
LR_LAM, LR_TMON, LR_GOUT, LR_SIZE = 0, 1, 2, 3
N_STATISTIC = 8  # g_1..g_7, then the score g


@njit(cache=True)
def lr_stream_step(buf, o, t, e1, e2, sgn, nis, so):
    """`LikelihoodRatioScore` at one sample on the bank's outputs at buf[g:] (g = buf[o +
    LR_GOUT]: score, kind, g_1..g_7): statistic (g_1..g_7, score) into buf[so:so + 8]; returns
    (alarm 0/1, isolated kind or -1). The residuals and context are not used."""
    g = int(buf[o + LR_GOUT])
    score = buf[g]
    for c in range(7):
        buf[so + c] = np.float64(np.float32(buf[g + 2 + c]))
    buf[so + 7] = score
    if t >= buf[o + LR_TMON] and score > buf[o + LR_LAM]:
        return 1, int(buf[g + 1])
    return 0, -1


class LikelihoodRatioScore(ScoreThreshold):
    """Threshold on the bank's log-likelihood ratio g(t), calibrated on healthy trials; isolated
    = the argmax hypothesis at alarmed samples (see the module doc). Keywords: the calibration
    keywords of `methods.decision.DecisionRule`."""

    name = "likelihood_ratio"
    stream_step = staticmethod(lr_stream_step)

    def stream_state(self, dt_s: float, generator_output: int = -1):
        """(state, N_STATISTIC) of `lr_stream_step` at period dt_s, reading the bank's score,
        kind and g_1..g_7 at buf[generator_output:generator_output + 9]."""
        self.check_period(dt_s)
        if generator_output < 0:
            raise ValueError("LikelihoodRatioScore's stream reads the bank's score from the "
                             "generator's outputs: generator_output must be their index")
        s = np.zeros(LR_SIZE)
        s[LR_LAM] = float(self.threshold_)
        s[LR_TMON] = self.t_monitor_s
        s[LR_GOUT] = generator_output
        return s, N_STATISTIC
