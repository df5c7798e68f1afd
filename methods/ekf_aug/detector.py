"""A leak-estimating EKF: the working EKF with the three leak coefficients as states.

The filter (`methods.ekf_aug.kernel`) is the benchmark's working EKF (conf/method/ekf.yaml:
sensor-variance R, pressure process noise 1e9 Pa^2, end stops modelled) whose state also holds
k_el1, k_el2, k_i
(random walks, clamped at >= 0), with the laminar leak flows q_el1 = k_el1 (p1 - pe),
q_el2 = k_el2 (p2 - pe), q_i = k_i (p1 - p2) in its pressure equations, estimated online from
the same three measurements. It is its own decision rule: it alarms when a coefficient is
significantly above zero by its own covariance, and the coefficient that is says which leak.

Decision: the z-score rule `methods.decision.ZScore` (``decision``, built from the decision
group's calibration keys: warmup_s, reference_s, target_fa_per_h, hold_s, tail), on the three
coefficients (j; P_jj the filter's posterior variance)
--------
z_j(t)     k_hat_j(t) / sqrt(P_jj(t)): the coefficient's z-score by the filter's own covariance
z(t)       max_j z_j(t)
t_mon      max(warmup_s, reference end): alarms are possible only from then on, as for every
           rule (the kernel has no reference window; the reference window only keeps the
           monitored time, and so the false-alarm rate per hour, the same as the residual
           methods')
lambda     the threshold on z, calibrated on the healthy calibration trials to
           target_fa_per_h by the calibration every rule uses (held z over hold_s -> per-trial
           maxima over the monitored samples -> `methods.decision.calibration`), so this method
           runs at the same false-alarm rate as every other; a fixed n-sigma rule (alarm when
           k_hat - n sqrt(P) > 0) would not, since the clamp at zero and the filter's
           inconsistency on the deviating plants make z's healthy law unknown
alarm      z(t) > lambda at t >= t_mon; isolated = the kind of argmax_j z_j (k_el1: external_1,
           k_el2: external_2, k_i: internal) at alarmed samples

Two simultaneous leaks: each coefficient tracks its own leak (the three flows enter the
pressure equations differently: k_el1 only chamber 1, k_el2 only chamber 2, k_i both, with
opposite signs and the sign of p1 - p2), so with external_1 + internal both k_el1 and k_i rise;
the alarm fires on whichever z crosses first and isolation reports the largest z only (the
`isolated` code is a single kind; the `estimates` show both).

Orifice-law leaks: the model's leak law is laminar, so it mismatches a flow proportional to
ssqrt(dp): the estimated k follows the effective coefficient q / dp, which varies with the
pressure drop (larger where the drop is small), so the size estimate is biased by the
operating pressures; the benchmark reports the bias (fault_size_indicator and
estimated_leak_lpm against the truth). Ramp onsets are tracked with the random walk's lag.

Detections
----------
residual (k, n, 2)        a-priori pressure innovations e1, e2 (Pa)
statistic (k, n, 4)       z_el1, z_el2, z_i, z (the change columns of trials.csv read z_el1, z_el2)
threshold (4,)            lambda on each channel
fault_size_indicator (k,) the estimated coefficient (m^3/(s Pa)) of the kind isolated at the
                          trial's last alarmed sample (of argmax_j z_j if it never alarmed), at
                          the trial's end
estimated_leak_lpm (k,)   the mean estimated leak flow after the first counted alarm (L/min):
                          |k_hat x drop| of that kind (the laminar law), the drop from the
                          filter's prior pressure estimates (p1_hat - pe, p2_hat - pe or
                          p1_hat - p2_hat), averaged over the samples from the first counted
                          alarm to the end, x 6e4; NaN on trials without a counted alarm. It
                          includes the 1-3 s in which k_hat settles, so it runs a few per cent
                          below the true mean flow (-3 to -10% at the Table 2 low levels)
score (k,)                max over monitored t of the held z / lambda (> 1 iff a counted alarm)
estimates                 p1_hat_pa, p2_hat_pa (prior pressures, Pa); k_el1_hat, k_el2_hat,
                          k_i_hat (m^3/(s Pa)) and k_el1_sd, k_el2_sd, k_i_sd (sqrt of their
                          posterior variances, m^3/(s Pa)), each (k, n) float32
status                    'ok' | 'diverged' (outputs NaN from then on; no alarm)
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
from methods.decision import (NO_DECISION, ZScore, first_counted_start, held_samples,
                              samples_in, votes_from)
from methods.ekf.detector import check_filter_keywords
from methods.ekf.kernel import STATUS_NAMES
from methods.ekf_aug.kernel import K_UNIT, LEAK_STATES, ekf_aug_batch
from methods.ekf_aug.stream import X_OUT, ekf_aug_step, pack_state

__all__ = ["END_STOP_TOL_M", "EKFAugDetector", "M3PS_TO_LPM", "hold_through_contact", "in_contact"]

# a measured position within this of a stroke end is contact with the stop: ten encoder steps
# (0.03 mm each), well above the sensor's resolution and far below any stroke a trial uses
END_STOP_TOL_M = 3e-4

M3PS_TO_LPM = 6e4  # m^3/s -> L/min


class EKFAugDetector(ScorerDetector):
    """Leak-augmented EKF with a calibrated z-score alarm (see the module doc).

    Parameters (stored unchanged; conf/method/ekf_aug.yaml holds the values)
    ----------
    q_diag, r_diag, p0_diag, x0, v0_mps, dp_floor_pa, end_stops
        The working EKF's (`methods.ekf.EKFDetector`), SI, for the six plant states
    leak_q : 3 floats       random-walk variance per step of [k_el1, k_el2, k_i],
                            in (1e-12 m^3/(s Pa))^2
    leak_p0 : 3 floats      their initial variances, same unit
    leak_x0 : 3 floats      their initial values (1e-12 m^3/(s Pa)), >= 0
    decision : ZScore       the z-score rule and its calibration keywords (warm-up, reference
                            window, target rate, hold, tail), from the decision group
                            (`score_rule`); its defaults if None
    name : str              the name in tables

    Fitted: ``decision_`` (the calibrated rule), ``plant_``, ``n_calibration_ok_`` (calibration
    trials whose filter stayed ok).
    """

    supervised = False
    score_rule = ZScore  # the rule it takes, built from the decision group's calibration keys
    stream_step = staticmethod(ekf_aug_step)
    predicts_missing = True  # a NaN measurement: no update, the prior predicted through
    # where its stream state holds k_hat (3), then k_sd (3), in K_UNIT (for its rule's stream)
    stream_output_offset = X_OUT + 2

    def __init__(self, q_diag, r_diag, p0_diag, x0, leak_q=(1e-5, 1e-5, 1e-5),
                 leak_p0=(4.0, 4.0, 4.0), leak_x0=(0.0, 0.0, 0.0), v0_mps=1e-3,
                 dp_floor_pa=1e4, end_stops=True, decision=None, name="ekf_aug"):
        self.q_diag = q_diag
        self.r_diag = r_diag
        self.p0_diag = p0_diag
        self.x0 = x0
        self.leak_q = leak_q
        self.leak_p0 = leak_p0
        self.leak_x0 = leak_x0
        self.v0_mps = v0_mps
        self.dp_floor_pa = dp_floor_pa
        self.end_stops = end_stops
        self.decision = ZScore() if decision is None else decision
        self.name = name
        self._validate()

    # ---- keywords ---------------------------------------------------------------------------
    def _validate(self) -> None:
        if not isinstance(self.decision, ZScore):
            raise ConfigError("decision", type(self.decision).__name__,
                              f"{type(self).__name__} takes a ZScore rule (its score_rule)")
        check_filter_keywords(self.q_diag, self.r_diag, self.p0_diag, self.x0, self.v0_mps,
                              self.dp_floor_pa, self.end_stops)
        for key in ("leak_q", "leak_p0", "leak_x0"):
            v = getattr(self, key)
            if isinstance(v, (str, bytes)) or not hasattr(v, "__len__") or len(v) != 3:
                raise ConfigError(f"method.{key}", v, "must be 3 numbers [k_el1, k_el2, k_i]")
            for x in v:
                check_number(f"method.{key}", x, "must be finite and >= 0", lambda y: y >= 0)

    def x0_array(self) -> np.ndarray:
        """x0 (6,) float64, SI, NaN for a null entry (filled by the first measurement)."""
        return np.array([np.nan if v is None else float(v) for v in self.x0])

    def stream_state(self, dt_s: float, needs: tuple = ()) -> np.ndarray:
        """The state of `stream_step` for this fitted filter at period dt_s (s) (it gives no
        context, so ``needs`` changes nothing)."""
        return pack_state(self.plant_, self.q_diag, self.r_diag, self.p0_diag, self.x0_array(),
                          self.leak_q, self.leak_p0, self.leak_x0, self.v0_mps,
                          self.dp_floor_pa, self.end_stops, dt_s)

    # ---- the filter -------------------------------------------------------------------------
    def filter(self, data: Measurements) -> dict:
        """Run the augmented filter on every trial of ``data`` (in chunks of CHUNK_TRIALS).

        Returns a dict of arrays: residual (k, n, 2) Pa, p_hat (k, n, 2) Pa, k_hat and k_sd
        (k, n, 3) in 1e-12 m^3/(s Pa), status (k,) int8 codes.
        """
        parts = []
        for i in range(0, data.n_trials, CHUNK_TRIALS):
            d = data.select(np.arange(i, min(i + CHUNK_TRIALS, data.n_trials)))
            parts.append(ekf_aug_batch(self.plant_, d.u_v, d.x_m, d.p1_pa, d.p2_pa, d.dt_s,
                                       self.q_diag, self.r_diag, self.p0_diag, self.x0_array(),
                                       self.leak_q, self.leak_p0, self.leak_x0,
                                       v0_mps=self.v0_mps, dp_floor_pa=self.dp_floor_pa,
                                       end_stops=self.end_stops))
        names = ("residual", "p_hat", "k_hat", "k_sd", "status")
        return {name: np.concatenate([p[j] for p in parts], axis=0) for j, name in enumerate(names)}

    @staticmethod
    def z_scores(k_hat, k_sd) -> np.ndarray:
        """z (k, n, 3) = k_hat / k_sd (0 where both are 0; NaN where the filter diverged)."""
        return ZScore.scores(k_hat, k_sd)[0]

    # ---- fit / run --------------------------------------------------------------------------
    def fit(self, calibration: Measurements, plant: PlantParams, training=None, validation=None):
        """Calibrate the rule's lambda on the HEALTHY calibration trials (the filter itself learns
        nothing): the excursions of the held z (its counted runs at every threshold) of the
        trials whose filter stayed ok."""
        self._validate()
        self.plant_ = plant
        rule = copy.deepcopy(self.decision)

        def score_and_ok(out, win):
            zmax = rule.scores(out["k_hat"], out["k_sd"])[1]
            return zmax, (out["status"] == 0) & np.isfinite(zmax[:, win.monitored]).all(axis=1)

        return self._calibrate(calibration, rule, score_and_ok)

    def run(self, data: Measurements) -> Detections:
        if not hasattr(self, "decision_"):
            raise RuntimeError(f"{self.name}.run before fit")
        rule = self.decision_
        win = rule.windows(data.t_s)
        rule.check_period(win.dt_s)
        # bad samples (`methods.bad_samples`): the filter predicts through them, the rule
        # (memoryless) holds its last good sample's outputs over them
        skipped = bad_samples(self.plant_, data)
        any_bad = skipped.any()
        out = (generator_outputs(self.filter, skip_measurements(data, skipped), skipped)
               if any_bad else self.filter(data))
        k, n = data.n_trials, data.n_samples
        lam = rule.threshold_
        z, zmax, kind = rule.scores(out["k_hat"], out["k_sd"])
        ok = out["status"] == 0
        alarm = rule.alarm(zmax, win) & ok[:, None]
        if any_bad:
            z, zmax = hold_last(z, ~skipped, np.nan), hold_last(zmax, ~skipped, np.nan)
            kind, alarm = hold_last(kind, ~skipped), hold_last(alarm, ~skipped, False)
        isolated = np.where(alarm, kind, NO_DECISION).astype(np.int8)
        finite = ok & np.isfinite(zmax[:, win.monitored]).all(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            score = rule.peaks(zmax, win, finite) / lam

        rows = np.arange(k)
        # the kind sized: the majority of the isolated codes from the first counted alarm on
        start = first_counted_start(alarm, held_samples(rule.hold_s, win.dt_s))
        counted = start < n
        after = np.arange(n)[None, :] >= start[:, None]
        votes = votes_from(isolated, after, (1, 2, 3))
        size_kind = np.where(votes.max(axis=1) > 0, votes.argmax(axis=1), kind[:, -1] - 1)
        k_hat_si = out["k_hat"].astype(np.float64) * K_UNIT
        # at an end stop the ram cannot move: the chamber equations no longer tell a leak from
        # a flow into the cylinder and the filter's coefficient and pressure estimates wander
        # (k_hat to 0, p_hat by 1e7 Pa). On samples in contact with a stop each coefficient is
        # held at its value on the last sample out of contact, and the flow's pressure drop is
        # taken from the measured pressures, which a stop does not disturb
        k_used = hold_through_contact(k_hat_si, data, self.plant_)
        size = k_used[rows, -1, size_kind]

        # mean estimated flow of the isolated kind from the first counted alarm on
        p1 = np.asarray(data.p1_pa, dtype=np.float64)
        p2 = np.asarray(data.p2_pa, dtype=np.float64)
        pe = self.plant_.pe_pa
        drops = np.stack([p1 - pe, p2 - pe, p1 - p2], axis=-1)
        flow = np.abs(k_used[rows, :, size_kind] * drops[rows, :, size_kind])
        with np.errstate(invalid="ignore", divide="ignore"):
            lpm = np.where(after, flow, 0.0).sum(axis=1) / after.sum(axis=1) * M3PS_TO_LPM
        lpm = np.where(counted & ok, lpm, np.nan)

        statistic = np.concatenate([z, zmax[:, :, None]], axis=-1).astype(np.float32)
        estimates = {"p1_hat_pa": out["p_hat"][:, :, 0], "p2_hat_pa": out["p_hat"][:, :, 1]}
        for j, name in enumerate(LEAK_STATES):
            estimates[f"{name}_hat"] = (out["k_hat"][:, :, j] * np.float32(K_UNIT))
            estimates[f"{name}_sd"] = (out["k_sd"][:, :, j] * np.float32(K_UNIT))
        status = np.array(STATUS_NAMES, dtype=object)[out["status"]]
        return Detections(residual=out["residual"], statistic=statistic, alarm=alarm,
                          isolated=isolated, fault_size_indicator=size, status=status,
                          score=score, estimates=estimates, estimated_leak_lpm=lpm,
                          threshold=np.full(4, lam), bad_sample=skipped if any_bad else None)


def in_contact(data: Measurements, plant: PlantParams) -> np.ndarray:
    """(k, n) bool: samples whose measured position lies within END_STOP_TOL_M of a stroke end
    (the plant's x_min_m, x_max_m)."""
    x = np.asarray(data.x_m, dtype=np.float64)
    return (x >= plant.x_max_m - END_STOP_TOL_M) | (x <= plant.x_min_m + END_STOP_TOL_M)


def hold_through_contact(values: np.ndarray, data: Measurements, plant: PlantParams) -> np.ndarray:
    """values (k, n, c) with every sample in contact with an end stop (`in_contact`) replaced
    by the trial's last sample out of contact (its first sample's while none has been): at a
    stop the ram cannot move, the chamber equations no longer tell a fault's flow from a flow
    into the cylinder, and a filter's fault parameters wander."""
    contact = in_contact(data, plant)
    j = np.arange(contact.shape[1])[None, :]
    last_free = np.maximum.accumulate(np.where(contact, -1, j), axis=1)
    return np.take_along_axis(values, np.maximum(last_free, 0)[:, :, None], axis=1)
