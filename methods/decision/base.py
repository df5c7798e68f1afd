"""What every decision rule shares: its keywords, fitted state, windows, calibration and output.

A rule is a small class over a residual or a score, in the manner of TimeEval's thresholding
strategies: constructor keywords stored unchanged (scikit-learn style), `fit(...) -> self` on
healthy calibration trials, `apply(...)`, and the fitted state as a flat dict of numbers and
arrays (no pickle). Every rule takes the calibration keywords of `DecisionRule` (warm-up,
reference window, target rate, hold, tail) and sets its threshold through
`methods.decision.calibration`.

Streaming: a rule class has ``stream_step``, a numba function ``(buf, o, t, e1, e2, sgn, nis,
so) -> (alarm, isolated)`` over its state at ``buf[o:]`` (writing its statistic at
``buf[so:so + n_statistic]``), and ``stream_state(dt_s, generator_output=-1) -> (state,
n_statistic)``, the fitted rule's initial state; ``isolated`` < -1 is an error code
(`STREAM_BUFFER_FULL`).
"""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np

from datasets.errors import ConfigError
from methods.checks import check_number
from methods.decision.calibration import CALIBRATION_METHODS, TAILS, threshold_at_rate
from methods.decision.windows import MonitorWindows, monitor_windows

__all__ = ["CONTEXT", "DecisionOutput", "DecisionRule", "STREAM_BUFFER_FULL"]

# Context keys a rule may need (`DecisionRule.needs`), each a (k, n) array over the trials:
CONTEXT = {
    "dp_sign": "sign(p1 - p2) of the MEASURED pressures (-1, 0, 1), per sample",
    "nis": "the filter's normalised innovation squared e^T S^-1 e, with its own innovation "
           "covariance S, per sample",
}
STREAM_BUFFER_FULL = -3  # a stream's isolated code: it began too early for its reference buffer


@dataclass
class DecisionOutput:
    """What a decision rule says about k trials of n samples with c residual channels.

    statistic (k, n, c)        the rule's statistic per channel (MovingAverage: the moving average
                               of |e|, Pa), in the residual's float dtype (at least float32)
    alarm (k, n) bool          raw alarm (the metrics count it once it holds `hold_s`)
    isolated (k, n) int8       -1 where not alarmed, else the isolated label code at that sample
    fault_size_indicator (k,)  the rule's measure of the leak's size (MovingAverage: Pa, see its
                               docstring)
    score (k,)                 one number per trial for AUROC: max held statistic / threshold
                               (> 1 iff the trial has a counted alarm); NaN on non-finite trials
    threshold (c,)             per-channel alarm level (MovingAverage: Pa of change from the
                               trial's reference), for figures
    reference (k, c)           each trial's reference level of the statistic (Pa)
    """

    statistic: np.ndarray
    alarm: np.ndarray
    isolated: np.ndarray
    fault_size_indicator: np.ndarray
    score: np.ndarray
    threshold: np.ndarray
    reference: np.ndarray


class DecisionRule:
    """Base of decision rules (see the module doc).

    Calibration keywords (stored unchanged, validated by `_validate`)
    --------------------
    warmup_s : float        no alarm before this time (s)
    reference_s : (r0, r1)  each trial's reference window [r0, r1) (s); any sequence of 2
    target_fa_per_h : float target false alarms per hour of monitored healthy operation
    hold_s : float          an alarm counts once it holds this long (s); must equal the
                            metrics' hold_s for the calibrated rate to be the counted rate
    tail : str              extreme-value law for targets beyond the calibration sample:
                            'gumbel' or 'gev' (`calibration.calibrate_threshold`)

    ``context`` is a dict of per-sample side information, each ``(k, n)`` over the same trials
    as the residual, that a rule may need beyond the residual (`CONTEXT` lists the keys); the
    class attribute ``needs`` names the keys a rule uses, and `methods.base.ResidualDetector`
    hands over exactly those (and refuses, with a `ConfigError`, a rule whose needs its
    generator cannot meet). ``name`` is the rule's name in the ``decision`` config group.
    Invalid keywords raise `ConfigError` (a ValueError) named by the keyword alone
    (``window_s``); the caller knows the config group it came from.
    """

    _calibrated = ("threshold_", "n_calibration_", "calibration_method_code_",
                   "target_probability_", "runs_per_alarm_", "dt_s_")
    _fitted: tuple = _calibrated  # names of the learned attributes that `state` holds
    name = "rule"
    needs: tuple = ()    # context keys the rule uses (see `CONTEXT`)

    def _init_calibration(self, warmup_s, reference_s, target_fa_per_h, hold_s, tail) -> None:
        self.warmup_s = warmup_s
        self.reference_s = reference_s
        self.target_fa_per_h = target_fa_per_h
        self.hold_s = hold_s
        self.tail = tail

    def get_params(self) -> dict:
        sig = inspect.signature(type(self).__init__)
        return {p: getattr(self, p) for p in sig.parameters if p != "self"}

    # ---- keywords ---------------------------------------------------------------------------
    def _validate(self) -> None:
        """`ConfigError` naming the keyword for any invalid calibration keyword."""
        check_number("warmup_s", self.warmup_s, "must be >= 0", lambda v: v >= 0)
        check_number("target_fa_per_h", self.target_fa_per_h, "must be > 0", lambda v: v > 0)
        check_number("hold_s", self.hold_s, "must be >= 0", lambda v: v >= 0)
        if self.tail not in TAILS:
            raise ConfigError("tail", self.tail, f"must be one of {', '.join(TAILS)}")
        ref = self.reference_s
        if isinstance(ref, (str, bytes)) or not hasattr(ref, "__len__") or len(ref) != 2:
            raise ConfigError("reference_s", ref, "must be a pair [start, end] in s")
        r0 = check_number("reference_s", ref[0], "start must be >= 0", lambda v: v >= 0)
        check_number("reference_s", ref[1], "must be increasing: end > start", lambda v: v > r0)

    @property
    def reference_window(self) -> tuple:
        """(r0, r1) of the reference window as floats (s)."""
        return tuple(float(v) for v in self.reference_s)

    @property
    def t_monitor_s(self) -> float:
        """max(warmup_s, r1): the first time an alarm is possible (s)."""
        return max(float(self.warmup_s), self.reference_window[1])

    def windows(self, t_s) -> MonitorWindows:
        """The reference and monitored windows of trials sampled at t_s (`monitor_windows`);
        a fitted rule also takes times that skip samples of its period (the good samples of a
        trial with bad samples, `methods.bad_samples`)."""
        return monitor_windows(t_s, self.reference_window, self.warmup_s, self.hold_s,
                               getattr(self, "dt_s_", None))

    # ---- calibration ------------------------------------------------------------------------
    def _set_threshold(self, excursions, win: MonitorWindows) -> None:
        """The threshold at target_fa_per_h counted false alarms per hour from the healthy
        calibration trials' `Excursions` of the held statistic over the monitored window `win`
        (or their per-trial maxima; NaN: a trial left out), by `threshold_at_rate`."""
        th = threshold_at_rate(excursions, self.target_fa_per_h, win.monitored_h, self.tail)
        self.threshold_ = th.threshold
        self.n_calibration_ = th.n_calibration
        self.calibration_method_code_ = th.method_code
        self.target_probability_ = th.probability
        self.runs_per_alarm_ = th.runs_per_alarm
        self.dt_s_ = win.dt_s

    @property
    def calibration_method_(self) -> str:
        """'empirical', 'gumbel' or 'gev': how `fit` reached the target (`calibrate_threshold`)."""
        return CALIBRATION_METHODS[int(self.calibration_method_code_)]

    def check_period(self, dt_s: float) -> None:
        """RuntimeError before `fit`; ValueError if dt_s is not the calibration's period."""
        if not hasattr(self, "threshold_"):
            raise RuntimeError(f"{type(self).__name__}: apply or stream before fit")
        if not math.isclose(float(dt_s), float(self.dt_s_), rel_tol=1e-6):
            raise ValueError(f"sample period {dt_s:g} s differs from the calibration's "
                             f"{self.dt_s_:g} s")

    # ---- state ------------------------------------------------------------------------------
    def state(self) -> dict:
        """Fitted attributes (arrays and scalars only), for `from_state`."""
        if not hasattr(self, "threshold_"):
            raise RuntimeError(f"{type(self).__name__} is not fitted")
        return {name: np.array(getattr(self, name)) for name in self._fitted}

    @classmethod
    def from_state(cls, params: dict, state: dict):
        """A fitted rule from its constructor keywords and `state()`."""
        rule = cls(**params)
        for name in cls._fitted:
            value = np.asarray(state[name])
            setattr(rule, name, value.item() if value.ndim == 0 else value.copy())
        return rule

    def stream_state(self, dt_s: float, generator_output: int = -1):
        """(state float64 array, n_statistic) of the fitted rule's stream at period dt_s."""
        raise NotImplementedError(f"decision rule {type(self).__name__} has no streaming form")
