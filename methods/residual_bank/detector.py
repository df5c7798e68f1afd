"""Structured residuals from the model's MSO sets, isolated by the fault signature matrix.

The generator (`methods.residual_bank.kernel`) computes four flow residuals (L/min), each the
residual of one MSO set of the actuator's structural model (`methods.residual_bank.signature`;
`datasets.structure_model`, the load force an unknown input): r1 and r2 the flow balances of
chamber 1 and chamber 2, r6 = r1 + r2 (their sum, free of the internal flow and of the ram's
velocity) and r7 (the balance of the chamber the supply does not feed at the time). None uses
the ram's force balance, so the unknown load is decoupled; the ram's velocity comes from the
measured position, differentiated causally: the backward difference low-passed by a first-order
filter of time constant tau = 1 / (2 pi filter_hz), i.e. s / (tau s + 1), bandwidth filter_hz
(10 Hz by default: twenty times the 0.5 Hz test signal, a sixth of the spool's 100 Hz), and
the pressures' derivatives alike. A leak adds its flow to the residuals that see it
(r1 = q_el1 + q_i, r2 = q_el2 - q_i), in L/min.

Decision (its own rule, `methods.residual_bank.rule.SignatureTest`, built from the decision
group's calibration keys: warmup_s, reference_s, target_fa_per_h, hold_s, tail)
--------
d_c(t)      the causal moving mean over window_s of r_i (c = i) and of sign(p1 - p2) r_i
            (c = 4 + i), minus its mean over the trial's reference window (L/min)
level_c     |d_c| / lambda_c, lambda_c the channel's median healthy maximum (its scale)
z(t)        max_c level_c; alarm: z > lambda_z at t >= t_mon, lambda_z calibrated on the
            healthy calibration trials to target_fa_per_h (the shared calibration path)
fired_i     residual i fired: either of its channels above lambda_z, and its change (L/min)
            at least decoupling_rel times the largest residual change (a decoupled residual is
            decoupled only to the model's accuracy: the bulk modulus and supply pressure of a
            trial differ from the nominal ones by up to 1 % and 0.2 % under
            variability=paper, 5 % and 1 % under rig)
isolated    the FSM column nearest the fired pattern (`signature.isolate`): fewest disagreeing
            residuals, then the quietest decoupled residuals; label codes 1-7
            (`datasets.faults.CODES`)
envelope    on by default (``envelope_supply_rel`` 0.01, ``envelope_beta_rel`` 0.05, the
            rig's spread; 0 and 0 switch it off): level_c is taken
            as max(|d_c| - E_c, 0) / lambda_c, E_c the largest change of the channel's mean
            that a relative error of the nominal supply pressure or bulk modulus within the
            bounds (constant or drifting) can make at the current operating point, to first
            order (`kernel.test_sample`). The thresholds are calibrated without it (they are
            the nominal model's healthy variation), so it only widens them: on the paper's
            conditions the false-alarm rate can only fall below the target. The supply
            bound widens r1, r2 and r6 (each holds a supply-side flow) and not r7, which
            keeps small leaks detectable; with it on, the statistic's levels and
            fault_size_indicator are the changes beyond the envelope, and a position
            offset's onset impulse lies inside the supply bound (bias_x is not seen).

What cannot be isolated, and what is assumed instead:

- external_1 / bias_p1 and external_2 / bias_p2 have the same column (no residual of the
  three sensors separates them, `results/structure.md`). They are told apart by an assumed
  fault form: a leak only removes fluid, so the chamber's mean residual rises (d > 0); a
  transducer that reads high makes the predicted valve flow smaller on both strokes, so the
  mean falls (d < 0). A transducer that reads LOW would be taken for that chamber's leak.
- bias_x: structurally every residual here sees it; a constant offset, though, enters only
  through the chamber volumes (it has no derivative), 0.2 % for 0.5 mm, far below the
  noise, and its column (all ones) is in practice the pattern of several faults at once.
  What shows is its onset: a step of the reading is an impulse -A dx in r1 and +A dx in r2
  (r6 unchanged), the internal leak's pattern, which stays in the moving mean for one
  window. MSO 5, decoupled from bias_x, differs from r6 only by the volumes and would not
  tell them apart either. So an internal-leak pattern is reported as bias_x until its alarm
  run has lasted window_s + 5 tau (a leak persists, a step's impulse leaves the window): an
  internal leak is then isolated that much later, and a position bias that ramps in over longer than
  window_s is taken for an internal leak.

Detections
----------
residual (k, n, 4)        r1, r2, r6, r7 (L/min), NaN at skipped samples
statistic (k, n, 9)       level_0..7 (r1, r2, r6, r7, then their sign-weighted channels) and z;
                          channels 0 and 1 (r1, r2) feed the change columns of trials.csv
threshold (9,)            lambda_z on each channel
fault_size_indicator (k,) the largest change of a residual's mean at the trial's last sample,
                          max_i |d_i| over r1, r2, r6, r7 (L/min): an external leak's flow (its
                          chamber's residual and r6 carry it whole); NaN where status is not ok
estimated_leak_lpm (k,)   NaN
score (k,)                max over monitored t of the held z / lambda_z (> 1 iff a counted alarm)
status                    'ok' | 'error' (a residual not finite; no alarm on the trial)
"""
from __future__ import annotations

import copy
import math

import numpy as np

from datasets.batch import Measurements
from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.bad_samples import bad_samples
from methods.base import Detections, ScorerDetector
from methods.checks import check_number
from methods.decision.excursions import Excursions, held_excursions
from methods.decision.windows import held_samples
from methods.residual_bank.kernel import G_OUT, N_TEST, bank_batch, pack_generator
from methods.residual_bank.rule import SignatureTest, bank_stream_step
from methods.stream_common import STATUS

__all__ = ["ResidualBankDetector", "CALIBRATION_BLOCK"]

CALIBRATION_BLOCK = 32  # trials per kernel call while calibrating: bounds the float32 levels


class ResidualBankDetector(ScorerDetector):
    """MSO-set residuals with a fault-signature-matrix decision (see the module doc).

    Parameters (stored unchanged; conf/method/residual_bank.yaml holds the values)
    ----------
    filter_hz : float       bandwidth of the causal filtered derivative (Hz), > 0 and below
                            the Nyquist frequency of the data
    window_s : float        the moving mean of the test (s), > 0
    decoupling_rel : float  in [0, 1): a residual whose change is below this share of the
                            largest residual change counts as quiet for the isolation
    min_change_lpm : float  >= 0: no channel alarms on a change of its mean below this
                            (L/min), whatever the calibration gives (0: off)
    envelope_supply_rel : float  >= 0: the bound on the nominal supply pressure's relative
                            error (constant or drifting) that the test tolerates: each
                            channel's change is taken less the change such an error can make
                            at the current operating point (`kernel.test_sample`; 0: off;
                            the default, 0.01, is the rig's spread)
    envelope_beta_rel : float  >= 0: the same for the bulk modulus (default 0.05)
    decision : SignatureTest  its calibration keywords, from the decision group (`score_rule`)
    name : str              the name in tables

    Fitted: ``decision_`` (the calibrated test), ``plant_``, ``n_calibration_ok_``.
    """

    supervised = False
    score_rule = SignatureTest
    stream_step = staticmethod(bank_stream_step)
    predicts_missing = False  # a bad sample: the generator gets the last good one again
    stream_output_offset = G_OUT  # where its state holds r1, r2, r6, r7 for the test

    def __init__(self, filter_hz=10.0, window_s=4.0, decoupling_rel=0.1, min_change_lpm=0.0,
                 envelope_supply_rel=0.01, envelope_beta_rel=0.05, decision=None,
                 name="residual_bank"):
        self.filter_hz = filter_hz
        self.window_s = window_s
        self.decoupling_rel = decoupling_rel
        self.min_change_lpm = min_change_lpm
        self.envelope_supply_rel = envelope_supply_rel
        self.envelope_beta_rel = envelope_beta_rel
        self.decision = SignatureTest() if decision is None else decision
        self.name = name
        self._validate()

    def _validate(self) -> None:
        if not isinstance(self.decision, SignatureTest):
            raise ConfigError("decision", type(self.decision).__name__,
                              f"{type(self).__name__} takes a SignatureTest rule (its score_rule)")
        check_number("method.filter_hz", self.filter_hz, "must be > 0", lambda v: v > 0)
        check_number("method.window_s", self.window_s, "must be > 0", lambda v: v > 0)
        check_number("method.decoupling_rel", self.decoupling_rel, "must be in [0, 1)",
                     lambda v: 0 <= v < 1)
        check_number("method.min_change_lpm", self.min_change_lpm, "must be >= 0",
                     lambda v: v >= 0)
        for key in ("envelope_supply_rel", "envelope_beta_rel"):
            check_number(f"method.{key}", getattr(self, key), "must be in [0, 1)",
                         lambda v: 0 <= v < 1)

    def _check_rate(self, dt_s: float) -> None:
        if not float(self.filter_hz) < 0.5 / float(dt_s):
            raise ConfigError("method.filter_hz", self.filter_hz,
                              f"must be below the Nyquist frequency {0.5 / dt_s:g} Hz")

    @property
    def tau_s(self) -> float:
        """The filtered derivative's time constant 1 / (2 pi filter_hz) (s)."""
        return 1.0 / (2.0 * math.pi * float(self.filter_hz))

    def step_s(self, window_s: float) -> float:
        """How long (s) an internal-leak pattern is taken for a position step: the moving
        mean's window plus five time constants of the filtered derivative (the impulse's
        spread), so the impulse has left the mean."""
        return float(window_s) + 5.0 * self.tau_s

    def stream_state(self, dt_s: float, needs: tuple = ()) -> np.ndarray:
        """The generator's stream state at period dt_s (s) (``needs``: none used)."""
        self._check_rate(dt_s)
        return pack_generator(self.plant_, dt_s, self.tau_s)

    def _kernel(self, data: Measurements, rule: SignatureTest, n_window: int, decide: bool,
                skipped=None):
        """`bank_batch` on ``data`` with this rule's test state."""
        bad = np.zeros(np.shape(data.u_v), bool) if skipped is None else skipped
        # the fitted rule's share, as its stream reads it
        rel = float(getattr(rule, "decoupling_rel_", self.decoupling_rel))
        step_s = float(getattr(rule, "step_s_", 0.0))
        # calibration runs without the envelope (`fit`): the thresholds are those of the
        # nominal model's healthy variation, and the envelope only widens them
        envelope = getattr(rule, "envelope_", (0.0, 0.0))
        return bank_batch(pack_generator(self.plant_, data.dt_s, self.tau_s),
                          rule.test_state(n_window, decide, rel, step_s, envelope), data.t_s,
                          data.u_v, data.x_m, data.p1_pa, data.p2_pa, bad)

    # ---- fit / run --------------------------------------------------------------------------
    def fit(self, calibration: Measurements, plant: PlantParams, training=None, validation=None):
        """Calibrate the test on the HEALTHY calibration trials: each channel's scale, then
        lambda_z on z (two passes of the generator; it learns nothing else)."""
        self._validate()
        self.plant_ = plant
        rule = copy.deepcopy(self.decision)
        win = rule.windows(calibration.t_s)
        self._check_rate(win.dt_s)
        n_window = rule.n_window(self.window_s, win.dt_s)
        n_hold = held_samples(rule.hold_s, win.dt_s)
        k = calibration.n_trials
        blocks = [np.arange(i, min(i + CALIBRATION_BLOCK, k))
                  for i in range(0, k, CALIBRATION_BLOCK)]
        levels, n_ok = [], 0
        for idx in blocks:
            _, stat, _, _, _, status = self._kernel(calibration.select(idx), rule, n_window, False)
            ok = (status == 0) & np.isfinite(stat[:, win.monitored, :]).all(axis=(1, 2))
            n_ok += int(ok.sum())
            levels.append([held_excursions(stat[:, :, c], win.monitored, n_hold).where(ok)
                           for c in range(N_TEST)])
        if n_ok == 0:
            raise RuntimeError(f"{self.name}: every calibration trial failed; cannot calibrate")
        rule.fit_levels(levels, win)
        parts = []
        for idx in blocks:
            _, _, z, _, _, status = self._kernel(calibration.select(idx), rule, n_window, False)
            ok = (status == 0) & np.isfinite(z[:, win.monitored]).all(axis=1)
            parts.append(rule.excursions(z, win, ok))
        rule.calibrate(Excursions.concat(parts), win)
        if self.min_change_lpm > 0:  # a channel alarms at lambda_z lambda_c: floor that product
            rule.lam_c_ = np.maximum(rule.lam_c_, float(self.min_change_lpm) / rule.threshold_)
        rule.n_window_ = n_window
        rule.decoupling_rel_ = float(self.decoupling_rel)
        rule.step_s_ = self.step_s(n_window * win.dt_s)
        rule.envelope_ = (float(self.envelope_supply_rel), float(self.envelope_beta_rel))
        self.decision_ = rule
        self.n_calibration_ok_ = n_ok
        return self

    def run(self, data: Measurements) -> Detections:
        if not hasattr(self, "decision_"):
            raise RuntimeError(f"{self.name}.run before fit")
        rule = self.decision_
        win = rule.windows(data.t_s)
        rule.check_period(win.dt_s)
        skipped = bad_samples(self.plant_, data)
        res, stat, z, alarm, iso, status = self._kernel(data, rule, int(rule.n_window_), True,
                                                        skipped)
        ok = status == 0
        alarm &= ok[:, None]  # a trial whose residual failed raises no alarm at all
        iso[~ok] = -1
        finite = ok & np.isfinite(z[:, win.monitored]).all(axis=1)
        lam = float(rule.threshold_)
        with np.errstate(divide="ignore", invalid="ignore"):
            score = rule.peaks(z, win, finite) / lam
        k = data.n_trials
        lam_c = np.asarray(rule.lam_c_, np.float64)[:N_TEST // 2]
        size = (stat[:, -1, :N_TEST // 2].astype(np.float64) * lam_c).max(axis=1)
        size = np.where(ok, size, np.nan)
        return Detections(residual=res, statistic=stat, alarm=alarm, isolated=iso,
                          fault_size_indicator=size,
                          status=np.array(STATUS, dtype=object)[status], score=score,
                          estimates={}, estimated_leak_lpm=np.full(k, np.nan),
                          threshold=np.full(N_TEST + 1, lam),
                          bad_sample=skipped if skipped.any() else None)

