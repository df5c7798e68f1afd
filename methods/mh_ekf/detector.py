"""A multiple-hypothesis bank of augmented EKFs: one filter per fault hypothesis, decided by
likelihood.

Eight filters run side by side on the same measurements (`methods.mh_ekf.model`): each is the
working EKF (conf/method/ekf.yaml: sensor-variance R, pressure process noise 1e9 Pa^2, end stops
modelled) plus an unknown load force f_l on the ram (a random walk: a spring, a carried load or
an outside force the detectors are not told of) and, for each fault hypothesis h = external_1,
external_2, internal, bias_p1, bias_p2, bias_x, supply_drop, that fault's parameter theta_h (a
random walk from 0, kept >= 0: every fault of the benchmark has a fixed direction) in the
fault's own form: a laminar leak coefficient, an offset added to one sensor, or the relative
fall of the supply pressure. `none` has the load force only.

Decision (`methods.mh_ekf.kernel` and `methods.mh_ekf.rule.LikelihoodRatioScore`)
--------
l_h(t)     -(1/2) (e_h^T S_h^-1 e_h + ln det S_h): filter h's innovation log-likelihood
           (Gaussian, with its own innovation covariance S_h), up to a constant shared by all
L_h(t)     a L_h(t-1) + l_h(t), a = exp(-dt / forget_s): over an exponentially forgetting window
g(t)       max_{h != none} (L_h(t) - L_none(t)), the generalised likelihood ratio of the best
           fault hypothesis against `none`; kind(t) = its argmax
s(t)       asinh(g(t) / g0), the score: g mapped monotonically, linear below g0 = score_scale
           and logarithmic above, so that its healthy maxima (a cluster near 0 and a power-law
           tail) have a tail the calibration's Gumbel law can extrapolate
lambda     the threshold on s, calibrated on the healthy calibration trials to target_fa_per_h by
           the calibration every rule uses (held g over hold_s -> excursions over the monitored
           samples -> `methods.decision.calibration`): the filters' likelihoods are not those of
           a consistent filter on a plant that deviates from the model, so g's healthy law is
           unknown and a chi-square threshold would not keep the rate
alarm      s(t) > lambda at t >= t_mon = max(warmup_s, reference end); isolated = kind(t) at
           alarmed samples (label codes 1-7 of `datasets.faults.CODES`)

Why a GLR and not an IMM posterior: an IMM's mode posterior needs mode-transition probabilities
and mixes the filters' states, so one mis-set probability moves both the alarm time and every
filter's estimate, and its posterior saturates at 0/1 within a few samples on these
high-rate measurements, a poor score for a calibrated threshold. The forgetting GLR keeps the
filters independent (each estimates its own fault's size undisturbed) and leaves the
false-alarm rate to the shared calibration; the forgetting window forgets the start-up
transient and lets the score fall back after a passing disturbance.

Not every fault is isolable from x, p1, p2 with an unknown load (results/structure.md):
external_1 against bias_p1 and external_2 against bias_p2 differ only through the assumed fault
forms (a constant offset vs a flow proportional to the pressure drop), and the sign constraint
theta >= 0 (a leak lowers the pressure it drains, a biased transducer reads high).

Detections
----------
residual (k, n, 2)          a-priori pressure innovations e1, e2 of `none` (Pa)
statistic (k, n, 8)         g_1 .. g_7 (the log-likelihood ratios of each fault hypothesis
                            against none) and the score s, float32
threshold (8,)              lambda on each channel
fault_size_indicator (k,)   theta of the reported kind at the trial's end, in its SI unit
                            (`methods.mh_ekf.model.THETA_UNITS`); on samples in contact with
                            an end stop every theta is held at its value on the last sample out
                            of contact (`methods.ekf_aug.detector.hold_through_contact`: at a
                            stop the chamber equations no longer tell a fault's flow apart)
estimated_fault_size (k,)   the reported kind's size in its own unit (the `fault_size_unit` of
                            trials.csv): for a leak the mean estimated flow after the first
                            counted alarm (L/min: theta x the measured pressure drop of that
                            kind, |.|, x 6e4, averaged from the first counted alarm to the end);
                            for a bias (Pa or m) and a supply drop (1) theta at the trial's end
                            (a constant fault: its estimate has the most data there); NaN
                            without a counted alarm. The reported kind is the majority of the
                            isolated codes from the first counted alarm on (trials.csv's
                            isolated_kind)
estimated_leak_lpm (k,)     estimated_fault_size where the reported kind is a leak, else NaN
score (k,)                  max over monitored t of the held s / lambda (> 1 iff a counted alarm)
estimates                   p1_hat_pa, p2_hat_pa (prior pressures of none), load_force_n (f_l
                            of none), and theta_<hypothesis> of each fault filter (SI), (k, n)
status                      'ok' | 'diverged' (the none filter; outputs NaN from then on)
"""
from __future__ import annotations

import copy

import numpy as np

from datasets.batch import Measurements
from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.bad_samples import bad_samples, generator_outputs, hold_last, skip_measurements
from methods.base import CHUNK_TRIALS, Detections, ScorerDetector
from methods.checks import check_number
from methods.decision import NO_DECISION, TAILS, first_counted_start, held_samples, votes_from
from methods.ekf.detector import check_filter_keywords
from methods.ekf_aug.detector import hold_through_contact
from methods.ekf.kernel import STATUS_NAMES
from methods.mh_ekf.kernel import O_SCORE, mh_ekf_batch
from methods.mh_ekf.model import HYPOTHESES, N_HYP
from methods.mh_ekf.rule import LikelihoodRatioScore
from methods.mh_ekf.stream import M_OUT, mh_ekf_step, pack_state

__all__ = ["MHEKFDetector", "M3PS_TO_LPM"]

M3PS_TO_LPM = 6e4  # m^3/s -> L/min
FAULTS = HYPOTHESES[1:]


class MHEKFDetector(ScorerDetector):
    """Bank of augmented EKFs, one per fault hypothesis, with a calibrated GLR alarm (see the
    module doc).

    Parameters (stored unchanged; conf/method/mh_ekf.yaml holds the values)
    ----------
    q_diag, r_diag, p0_diag, x0, v0_mps, dp_floor_pa, end_stops
        The working EKF's (`methods.ekf.EKFDetector`), SI, for the six plant states
    load_q, load_p0 : float     random-walk variance per step and initial variance of the load
                                force (N^2)
    fault_q, fault_p0 : 7 floats  the same of each fault parameter, in the order external_1,
                                external_2, internal (m^3/(s Pa))^2, bias_p1, bias_p2 (Pa^2),
                                bias_x (m^2), supply_drop (1)
    forget_s : float            time constant of the log-likelihoods' forgetting (s), > 0
    nu : float                  degrees of freedom of the innovations' Student-t likelihood
                                (`methods.mh_ekf.kernel`), >= 0; 0 for a Gaussian
    score_scale : float         g0 of the score s = asinh(g / g0), > 0: about a healthy trial's
                                typical peak of g (`methods.mh_ekf.kernel`)
    tail : str or None          the extreme-value law of the calibration where it extrapolates
                                ('gumbel' | 'gev'), in place of the decision group's; None keeps
                                the group's. The score s = asinh(g / g0) maps a power-law tail
                                of g onto an exponential one, Gumbel's domain, where a GEV
                                fitted to a few maxima (one stick-slip event among
                                near-identical trials) can take a wild shape
    decision : LikelihoodRatioScore  the rule and its calibration keywords, from the decision
                                group (`score_rule`); its defaults if None
    name : str                  the name in tables

    Fitted: ``decision_``, ``plant_``, ``n_calibration_ok_``.
    """

    supervised = False
    score_rule = LikelihoodRatioScore
    stream_step = staticmethod(mh_ekf_step)
    predicts_missing = True  # a NaN measurement: no update, every prior predicted through
    stream_output_offset = M_OUT + O_SCORE  # the score, kind and g_1..g_7 for the rule's stream

    def __init__(self, q_diag, r_diag, p0_diag, x0, load_q=25.0, load_p0=1e6,
                 fault_q=(1e-29, 1e-29, 1e-29, 1e5, 1e5, 1e-14, 1e-8),
                 fault_p0=(4e-24, 4e-24, 4e-24, 1e11, 1e11, 1e-10, 1e-2), forget_s=5.0,
                 nu=4.0, score_scale=10.0, tail="gumbel", v0_mps=1e-3, dp_floor_pa=1e4, end_stops=True,
                 decision=None, name="mh_ekf"):
        self.q_diag = q_diag
        self.r_diag = r_diag
        self.p0_diag = p0_diag
        self.x0 = x0
        self.load_q = load_q
        self.load_p0 = load_p0
        self.fault_q = fault_q
        self.fault_p0 = fault_p0
        self.forget_s = forget_s
        self.nu = nu
        self.score_scale = score_scale
        self.tail = tail
        self.v0_mps = v0_mps
        self.dp_floor_pa = dp_floor_pa
        self.end_stops = end_stops
        self.decision = LikelihoodRatioScore() if decision is None else decision
        self.name = name
        self._validate()

    # ---- keywords ---------------------------------------------------------------------------
    def _validate(self) -> None:
        if not isinstance(self.decision, LikelihoodRatioScore):
            raise ConfigError("decision", type(self.decision).__name__,
                              f"{type(self).__name__} takes a LikelihoodRatioScore rule (its "
                              f"score_rule)")
        check_filter_keywords(self.q_diag, self.r_diag, self.p0_diag, self.x0, self.v0_mps,
                              self.dp_floor_pa, self.end_stops)
        for key in ("load_q", "load_p0"):
            check_number(f"method.{key}", getattr(self, key), "must be finite and >= 0",
                         lambda y: y >= 0)
        for key in ("fault_q", "fault_p0"):
            v = getattr(self, key)
            if isinstance(v, (str, bytes)) or not hasattr(v, "__len__") or len(v) != N_HYP - 1:
                raise ConfigError(f"method.{key}", v, f"must be {N_HYP - 1} numbers "
                                                      f"[{', '.join(FAULTS)}]")
            for x in v:
                check_number(f"method.{key}", x, "must be finite and >= 0", lambda y: y >= 0)
        check_number("method.forget_s", self.forget_s, "must be > 0 (s)", lambda y: y > 0)
        check_number("method.nu", self.nu, "must be >= 0 (0: Gaussian)", lambda y: y >= 0)
        check_number("method.score_scale", self.score_scale, "must be > 0", lambda y: y > 0)
        if self.tail is not None and self.tail not in TAILS:
            raise ConfigError("method.tail", self.tail, f"must be null or one of {', '.join(TAILS)}")

    def x0_array(self) -> np.ndarray:
        """x0 (6,) float64, SI, NaN for a null entry (filled by the first measurement)."""
        return np.array([np.nan if v is None else float(v) for v in self.x0])

    def _filter_args(self):
        return (self.q_diag, self.r_diag, self.p0_diag, self.x0_array(), self.load_q,
                self.load_p0, self.fault_q, self.fault_p0, self.forget_s, self.nu,
                self.score_scale)

    def stream_state(self, dt_s: float, needs: tuple = ()) -> np.ndarray:
        """The state of `stream_step` for this fitted bank at period dt_s (s) (it gives no
        context, so ``needs`` changes nothing)."""
        return pack_state(self.plant_, *self._filter_args(), self.v0_mps, self.dp_floor_pa,
                          self.end_stops, dt_s)

    # ---- the bank ---------------------------------------------------------------------------
    def filter(self, data: Measurements) -> dict:
        """Run the bank on every trial of ``data`` (in chunks of CHUNK_TRIALS): a dict of the
        arrays of `methods.mh_ekf.kernel.mh_ekf_batch` (residual, score, kind, llr, theta,
        load, p_hat, status)."""
        parts = []
        for i in range(0, data.n_trials, CHUNK_TRIALS):
            d = data.select(np.arange(i, min(i + CHUNK_TRIALS, data.n_trials)))
            parts.append(mh_ekf_batch(self.plant_, d.u_v, d.x_m, d.p1_pa, d.p2_pa, d.dt_s,
                                      *self._filter_args(), v0_mps=self.v0_mps,
                                      dp_floor_pa=self.dp_floor_pa, end_stops=self.end_stops))
        names = ("residual", "score", "kind", "llr", "theta", "load", "p_hat", "status")
        return {name: np.concatenate([p[j] for p in parts], axis=0) for j, name in enumerate(names)}

    # ---- fit / run --------------------------------------------------------------------------
    def fit(self, calibration: Measurements, plant: PlantParams, training=None, validation=None):
        """Calibrate lambda on the HEALTHY calibration trials (the filters learn nothing): the
        excursions of the held score of the trials whose none filter stayed ok."""
        self._validate()
        self.plant_ = plant
        rule = copy.deepcopy(self.decision)
        if self.tail is not None:
            rule.tail = self.tail
        return self._calibrate(calibration, rule, _score_and_ok)

    def run(self, data: Measurements) -> Detections:
        if not hasattr(self, "decision_"):
            raise RuntimeError(f"{self.name}.run before fit")
        rule = self.decision_
        win = rule.windows(data.t_s)
        rule.check_period(win.dt_s)
        # bad samples: the filters predict through them, the rule holds its last good sample
        skipped = bad_samples(self.plant_, data)
        any_bad = skipped.any()
        out = (generator_outputs(self.filter, skip_measurements(data, skipped), skipped)
               if any_bad else self.filter(data))
        k, n = data.n_trials, data.n_samples
        lam = float(rule.threshold_)
        score, kind, llr = out["score"], out["kind"], out["llr"]
        ok = out["status"] == 0
        alarm = rule.alarm(score, win) & ok[:, None]
        if any_bad:
            score, llr = hold_last(score, ~skipped, np.nan), hold_last(llr, ~skipped, np.nan)
            kind, alarm = hold_last(kind, ~skipped), hold_last(alarm, ~skipped, False)
        isolated = np.where(alarm, kind, NO_DECISION).astype(np.int8)
        finite = ok & ~np.isnan(score[:, win.monitored]).any(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            peak = rule.peaks(score, win, finite) / lam

        # the kind sized: the majority of the isolated codes from the first counted alarm on
        # (alarm is False wherever the none filter failed)
        start = first_counted_start(alarm, held_samples(rule.hold_s, win.dt_s))
        counted = start < n
        after = np.arange(n)[None, :] >= start[:, None]
        votes = votes_from(isolated, after, range(1, N_HYP))
        last_kind = np.clip(kind[:, -1].astype(np.int64), 1, N_HYP - 1)
        size_kind = np.where(votes.max(axis=1) > 0, votes.argmax(axis=1) + 1, last_kind)
        rows = np.arange(k)
        # each parameter held through end-stop contact, as ekf_aug's coefficients
        theta = hold_through_contact(out["theta"].astype(np.float64), data, self.plant_)
        theta_end = theta[rows, -1, size_kind] if n else np.full(k, np.nan)
        lpm = self._leak_flow_lpm(data, theta, size_kind, after)
        is_leak = size_kind <= 3
        est = np.where(counted, np.where(is_leak, lpm, theta_end), np.nan)
        leak_lpm = np.where(counted & is_leak, lpm, np.nan)

        statistic = np.concatenate([llr, score[:, :, None]], axis=-1).astype(np.float32)
        estimates = {"p1_hat_pa": out["p_hat"][:, :, 0], "p2_hat_pa": out["p_hat"][:, :, 1],
                     "load_force_n": out["load"]}
        for h, name in enumerate(FAULTS, start=1):
            estimates[f"theta_{name}"] = out["theta"][:, :, h]
        status = np.array(STATUS_NAMES, dtype=object)[out["status"]]
        return Detections(residual=out["residual"], statistic=statistic, alarm=alarm,
                          isolated=isolated, fault_size_indicator=theta_end, status=status,
                          score=peak, estimates=estimates, estimated_leak_lpm=leak_lpm,
                          estimated_fault_size=est, threshold=np.full(N_HYP, lam),
                          bad_sample=skipped if any_bad else None)

    def _leak_flow_lpm(self, data, theta, size_kind, after) -> np.ndarray:
        """(k,) mean |theta x drop| (L/min) of each trial's kind over the samples of ``after``,
        the drop from the measured pressures (p1 - pe, p2 - pe, p1 - p2); NaN for a trial whose
        kind is not a leak or that has no such sample."""
        p1 = np.asarray(data.p1_pa, dtype=np.float64)
        p2 = np.asarray(data.p2_pa, dtype=np.float64)
        pe = self.plant_.pe_pa
        drops = np.stack([p1 - pe, p2 - pe, p1 - p2], axis=-1)
        rows = np.arange(data.n_trials)
        leak = size_kind <= 3
        c = np.clip(size_kind, 1, 3)
        flow = np.abs(theta[rows, :, c] * drops[rows, :, c - 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            lpm = np.where(after, flow, 0.0).sum(axis=1) / after.sum(axis=1) * M3PS_TO_LPM
        return np.where(leak, lpm, np.nan)

    # ---- state ------------------------------------------------------------------------------
    def _rule_params(self) -> dict:
        params = self.decision.get_params()
        if self.tail is not None:
            params["tail"] = self.tail
        return params


def _score_and_ok(out: dict, win) -> tuple:
    """The bank's score (k, n) and its calibration trials: the none filter ok and the score
    not NaN over the monitored samples (-inf, every fault filter dropped, counts)."""
    score = out["score"]
    return score, (out["status"] == 0) & ~np.isnan(score[:, win.monitored]).any(axis=1)
