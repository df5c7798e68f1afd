"""The residual bank's decision: a structured hypothesis test on its four residuals, with the
shared calibration (`methods.decision.ScoreThreshold`), and the streaming steps of its
generator and of the test.

Calibration, on healthy calibration trials only (`SignatureTest.fit_levels`,
`SignatureTest.calibrate`): each of the eight test channels (`methods.residual_bank.kernel`)
first gets its own scale lambda_c, the median over the calibration trials of the maximum of
its held level |d_c|; then z = max_c |d_c| / lambda_c gets the threshold lambda_z at
target_fa_per_h by the shared calibration path. So the test as a whole (alarm: z > lambda_z)
runs at the target rate, and a residual fires when either of its channels exceeds lambda_z
times its own scale.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from methods.decision.excursions import Excursions
from methods.decision.score import ScoreThreshold
from methods.decision.windows import samples_in
from methods.residual_bank.kernel import (G_OUT, N_RES, N_SENS, N_TEST, T_GOUT, bank_sample,
                                          pack_test, test_sample)
from methods.residual_bank.signature import FSM

__all__ = ["SignatureTest", "bank_stream_step", "signature_stream_step"]


@njit(cache=True)
def bank_stream_step(buf, o, j, u, x, p1, p2):
    """The generator's stream step (`methods.streaming`): `bank_sample` on buf[o:]; returns
    (status, r1, r2 (L/min), NaN). r6 and r7 stay in its outputs for the test."""
    st = bank_sample(buf, o, j, u, x, p1, p2)
    return st, buf[o + G_OUT], buf[o + G_OUT + 1], np.float64(np.nan)


@njit(cache=True)
def signature_stream_step(buf, o, t, e1, e2, sgn, nis, so):
    """The test's stream step: `test_sample` on its state at buf[o:], reading the four
    residuals at the generator's outputs (buf[o + T_GOUT]); levels and z into buf[so:so + 9]."""
    g = int(buf[o + T_GOUT])
    return test_sample(buf, o, t, buf[g:g + N_RES + N_SENS], sgn, buf[so:so + N_TEST + 1], FSM)


class SignatureTest(ScoreThreshold):
    """The structured test's thresholds (see the module doc); keywords: the calibration
    keywords of `methods.decision.DecisionRule`, from the decision group.

    Fitted: ``threshold_`` (lambda_z), ``lam_c_`` (N_TEST scales, L/min), ``n_window_`` (the
    moving mean's samples), ``decoupling_rel_``, ``step_s_`` and ``envelope_`` (the detector's,
    for its stream), and the calibration's bookkeeping (`DecisionRule`).
    """

    name = "signature"
    stream_step = staticmethod(signature_stream_step)
    _fitted = ScoreThreshold._fitted + ("lam_c_", "n_window_", "decoupling_rel_", "step_s_",
                                        "envelope_")

    def fit_levels(self, parts, win) -> None:
        """Set ``lam_c_``, each channel's scale, from the per-channel `Excursions` of the held
        levels |d_c| of the healthy calibration trials (``parts``: per block, a list of N_TEST
        Excursions): the median over the trials of their maximum (L/min), the typical healthy
        excursion; the target rate is then met by lambda_z on the scaled channels' maximum.
        A median, not each channel's own threshold at the rate: a tail extrapolated from a
        small calibration set can miss by orders of magnitude on one channel and blind it."""
        lam = np.empty(N_TEST)
        for c in range(N_TEST):
            exc = Excursions.concat([p[c] for p in parts])
            peaks = exc.peak[np.isfinite(exc.peak) & (exc.peak > 0)]
            # a channel identically zero on healthy data would divide by zero: give it the
            # smallest positive scale instead (any change then fires it)
            lam[c] = float(np.median(peaks)) if peaks.size else np.finfo(np.float64).tiny
        self.lam_c_ = lam

    def test_state(self, n_window: int, decide: bool, decoupling_rel: float = 0.0,
                   step_s: float = 0.0, envelope=(0.0, 0.0)) -> np.ndarray:
        """The test's initial state (`kernel.pack_test`) with this rule's windows and, once
        fitted, its scales and threshold (before: unit scales, no decision); ``envelope`` the
        bounds (supply pressure, bulk modulus; relative) of the test's envelope."""
        r0, r1 = self.reference_window
        lam_c = getattr(self, "lam_c_", None)
        lam_z = float(getattr(self, "threshold_", np.inf))
        return pack_test(n_window, r0, r1, self.t_monitor_s, lam_c, lam_z, decide,
                         decoupling_rel, step_s, float(envelope[0]), float(envelope[1]))

    def stream_state(self, dt_s: float, generator_output: int = -1):
        """(state, N_TEST + 1) of `signature_stream_step` at period dt_s, reading the residuals
        at buf[generator_output:generator_output + 4]."""
        self.check_period(dt_s)
        if generator_output < 0:
            raise ValueError("SignatureTest reads the residuals from the generator's outputs: "
                             "generator_output must be their index in the stream's state")
        s = self.test_state(int(self.n_window_), True, float(self.decoupling_rel_),
                            float(self.step_s_), self.envelope_)
        s[T_GOUT] = generator_output
        return s, N_TEST + 1

    def n_window(self, window_s: float, dt_s: float) -> int:
        """The moving mean's length in samples."""
        return samples_in(window_s, dt_s)
