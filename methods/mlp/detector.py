"""A supervised detector: a small torch MLP that classifies sliding windows of the measurements.

Not a residual method: it has no plant model and does not use the `decision` group's moving
average. It learns, from labelled training trials (`benchmark.training`), to tell healthy
windows from windows of an external_1, external_2 or internal leak, and calibrates its alarm
threshold on the healthy calibration trials at the target false-alarm rate with the calibration
every rule uses: its rule (``decision``) is `methods.decision.ScoreThreshold`, built from the
decision group's calibration keys (warmup_s, reference_s, target_fa_per_h, hold_s, tail). The
window layout and the features are `methods.mlp.features`, the network and its training
`methods.mlp.network`.

Features (per window, computed vectorised over the batch)
--------
1. The four measured signals u (V), x (m), p1, p2 (Pa) are averaged over blocks of ``block_s``
   (10 ms: 10 samples at 1 kHz), which cuts the pressure noise by sqrt(10) and the work by 10.
2. Eight block series: the four block means and their rates (difference of consecutive block
   means / block_s: du/dt, the ram velocity dx/dt, dp1/dt, dp2/dt).
3. A window of ``window_s`` (one or more periods of the input) every ``hop_s``; over each window
   of the eight series: the 8 means, the 8 standard deviations and the 28 pairwise
   correlations (44 features; a correlation is 0 where a series is constant). Window sums come
   from cumulative sums, so every window of every trial costs O(1).
4. ``features`` picks the inputs: ``relative`` (the default) is the 44 features minus their
   mean over the windows that lie inside the reference window ``reference_s`` = [r0, r1) of the
   same trial (its own healthy level, as the moving-average rule uses; the decision group's
   window by default), so that a plant deviation or an operating point (input amplitude) largely
   cancels; ``absolute`` is the 44 features as they are (no reference needed); ``both`` is the
   two side by side (88 inputs). Trained on the default 3 V sine, ``relative`` detected the
   smallest leaks fastest, and was the only one of the three that still detected and isolated
   every kind on a 2 V sine (even without re-calibration); none of them transfers to a chirp
   input without retraining (its healthy windows are unlike any training window).
5. Each input is standardised by its mean and standard deviation over the training windows
   (learned in `fit`, never on calibration or evaluation data).

Network: inputs -> ``hidden`` ReLU layers -> 5 outputs: 4 class logits (healthy, external_1,
external_2, internal; the label codes 0-3) and a regression head for s = log10(k / 1e-12), k the
leak coefficient (m^3/(s Pa)). Loss: cross-entropy on every training window whose samples all
carry one label (windows straddling the onset are left out) and whose end is monitored
(t >= t_monitor), plus ``size_weight`` x mean squared error of s on the faulty windows. Adam
(``lr``, ``weight_decay``), minibatches of ``batch_size``, at most ``epochs`` epochs, early
stopping when the validation loss has not improved for ``patience`` epochs (the best epoch's
weights are kept). Deterministic for a ``seed`` on the CPU: `torch.manual_seed`,
`torch.use_deterministic_algorithms(True)` and ``n_threads`` threads during fit (the previous
torch settings are restored afterwards), and a numpy generator of ``seed`` for the minibatches.

Decision
--------
- P_c(j): the class probabilities of window j; Pbar_c: their causal moving average over the
  last round(smooth_s / hop_s) windows; q(j) = log(Pbar_1 + Pbar_2 + Pbar_3) - log(Pbar_0),
  the log-odds of "not healthy" (computed without cancellation; its sigmoid is 1 - Pbar_0).
- Per sample: the value of the latest complete window (zero-order hold at the full rate; before
  the first window is complete, the first window's value; no alarm is possible there).
- t_monitor = max(warmup_s, window_s, r1 unless features='absolute'): the first time an alarm is
  possible. Threshold: on each HEALTHY CALIBRATION trial j, M_j = max over monitored samples
  of the held q over round(hold_s / dt) samples (`ScoreThreshold.peaks`), so M_j > lambda iff
  the trial has an alarm that holds ``hold_s`` (as `benchmark.metrics` counts it); lambda from
  the M_j at ``target_fa_per_h`` (`ScoreThreshold.calibrate`, `methods.decision.calibration`).
  The threshold on the probability is sigmoid(lambda) (the extreme-value tail is fitted on the
  log-odds scale, where it is not squeezed against 1).
- alarm = q > lambda at monitored samples (i.e. smoothed P(not healthy) > sigmoid(lambda));
  isolated = the most probable leak class argmax_{c=1..3} Pbar_c where alarmed, else -1.

Detections
----------
residual (k, n, 4)    the unsmoothed class probabilities P_0..P_3 (healthy, external_1,
                      external_2, internal), held at the full rate
statistic (k, n, 5)   channel 0: smoothed P(not healthy) = 1 - Pbar_0 (the alarm statistic);
                      channel 1: the smoothed size output s = log10(k / 1e-12); channels 2-4:
                      Pbar_1, Pbar_2, Pbar_3. The evaluation's change columns read channels
                      0 and 1: the change of P(not healthy) and of the estimated log10 size.
fault_size_indicator  (k,) the estimated leak coefficient 1e-12 * 10**s at the trial's last
                      window (m^3/(s Pa)); meaningful on faulty trials only (trained on faulty
                      windows)
score (k,)            max over monitored t of the held smoothed P(not healthy) / sigmoid(lambda)
                      (> 1 iff a counted alarm)
status                'ok', or 'error' for a trial with a non-finite measurement
estimated_leak_lpm    NaN (the MLP estimates no flow)
threshold             None (the level is absolute, sigmoid(lambda) on channel 0, not a change
                      from a reference as the residual methods' figures assume)

Fitted state (`state()`): the network weights as numpy arrays (``w.<state_dict name>``), the
standardisation, and the calibrated rule's state (``decision.<name>``); `from_state` rebuilds
the network with `load_state_dict` (no pickle, no torch.load).
"""
from __future__ import annotations

import copy
import dataclasses
import math
import sys
import time

import numpy as np
from scipy.special import logsumexp

from datasets.batch import Measurements
from datasets.errors import ConfigError
from methods.bad_samples import hold_last, hold_measurements
from methods.base import BaseDetector, Detections
from methods.decision import (NO_DECISION, Excursions, MonitorWindows, ScoreThreshold,
                              moving_average)
from methods.mlp.features import FEATURE_SETS, log_moving_mean, window_features, window_layout
from methods.mlp.network import N_CLASSES, build_network, forward, torch_module, train_network

__all__ = ["MLPDetector", "SIZE_UNIT"]

SIZE_UNIT = 1e-12  # m^3/(s Pa): the size head regresses log10(k / SIZE_UNIT)
CHUNK_TRIALS = 64  # trials per feature/network pass: bounds memory on long calibrations


def _check(key, value, why, ok, integer=False):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ConfigError(key, value, "must be a number")
    if integer and (not float(value).is_integer()):
        raise ConfigError(key, value, "must be an integer")
    if not math.isfinite(float(value)) or not ok(float(value)):
        raise ConfigError(key, value, why)


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class MLPDetector(BaseDetector):
    """Sliding-window MLP classifier with a calibrated alarm threshold (see the module doc).

    Parameters (stored unchanged; conf/method/mlp.yaml holds the values)
    ----------
    window_s, hop_s, block_s : float  window length, hop between windows, block averaging (s);
                                      window and hop are whole numbers of blocks
    features : str                    'relative' | 'absolute' | 'both' (see the module doc)
    hidden : list of int              hidden layer widths
    epochs, patience : int            most epochs; early-stopping patience (epochs)
    lr, weight_decay : float          Adam learning rate and L2 weight decay
    batch_size : int                  minibatch (windows)
    size_weight : float               weight of the size regression loss
    seed, n_threads : int             torch/numpy seed and CPU threads of the training
    smooth_s : float                  moving average of the window outputs (s)
    decision : ScoreThreshold         the score rule and its calibration keywords (warm-up, the
                                      reference window of the relative features, target rate,
                                      hold, tail), from the decision group (`score_rule`); its
                                      defaults if None
    verbose : bool                    progress lines on stderr (per epoch)
    name : str                        the name in tables
    """

    supervised = True
    score_rule = ScoreThreshold  # the rule it takes, built from the decision group's keys
    _FITTED = ("feature_mean_", "feature_std_", "dt_s_", "n_features_", "best_epoch_",
               "best_validation_loss_")

    def __init__(self, window_s=2.0, hop_s=0.1, block_s=0.01, features="relative",
                 hidden=(64, 64), epochs=40, patience=6, lr=1e-3, weight_decay=1e-5,
                 batch_size=256, size_weight=0.1, seed=0, n_threads=1, smooth_s=1.0,
                 decision=None, verbose=True, name="mlp"):
        self.window_s = window_s
        self.hop_s = hop_s
        self.block_s = block_s
        self.features = features
        self.hidden = hidden
        self.epochs = epochs
        self.patience = patience
        self.lr = lr
        self.weight_decay = weight_decay
        self.batch_size = batch_size
        self.size_weight = size_weight
        self.seed = seed
        self.n_threads = n_threads
        self.smooth_s = smooth_s
        self.decision = ScoreThreshold() if decision is None else decision
        self.verbose = verbose
        self.name = name
        self._validate()

    # ---- keywords ---------------------------------------------------------------------------
    def _validate(self) -> None:
        pos = ("must be > 0", lambda v: v > 0)
        nonneg = ("must be >= 0", lambda v: v >= 0)
        for key, (why, ok) in {"window_s": pos, "hop_s": pos, "block_s": pos, "lr": pos,
                               "weight_decay": nonneg, "size_weight": nonneg,
                               "smooth_s": nonneg}.items():
            _check(f"method.{key}", getattr(self, key), why, ok)
        for key, minimum in {"epochs": 1, "patience": 1, "batch_size": 1, "seed": 0,
                             "n_threads": 1}.items():
            _check(f"method.{key}", getattr(self, key), f"must be an integer >= {minimum}",
                   lambda v, m=minimum: v >= m, integer=True)
        for key in ("window_s", "hop_s"):
            ratio = float(getattr(self, key)) / float(self.block_s)
            if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio) or round(ratio) < 1:
                raise ConfigError(f"method.{key}", getattr(self, key),
                                  f"must be a whole number of method.block_s={self.block_s:g} s")
        if round(float(self.window_s) / float(self.block_s)) < 3:
            raise ConfigError("method.window_s", self.window_s, "must span at least 3 blocks")
        h = self.hidden
        if isinstance(h, (str, bytes)) or not hasattr(h, "__len__") or not all(
                isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1 for v in h):
            raise ConfigError("method.hidden", h, "must be a list of layer widths >= 1")
        if not isinstance(self.decision, ScoreThreshold):
            raise ConfigError("decision", type(self.decision).__name__,
                              f"{type(self).__name__} takes a ScoreThreshold rule (its score_rule)")
        if not isinstance(self.verbose, (bool, np.bool_)):
            raise ConfigError("method.verbose", self.verbose, "must be true or false")
        if self.features not in FEATURE_SETS:
            raise ConfigError("method.features", self.features,
                              f"must be one of {', '.join(FEATURE_SETS)}")

    # ---- timing -----------------------------------------------------------------------------
    def layout(self, t_s, n_samples: int) -> dict:
        """`methods.mlp.features.window_layout` of trials of n_samples sampled at t_s (s) for
        this detector's windows."""
        rule = self.decision
        return window_layout(t_s, n_samples, self.window_s, self.hop_s, self.block_s,
                             self.features, rule.reference_s, rule.warmup_s, rule.hold_s,
                             self.smooth_s)

    @staticmethod
    def monitor_windows(lay: dict) -> MonitorWindows:
        """The rule's windows on the layout's samples: monitored from its t_mon (the first
        complete window counts too), the reference window of the rule's keys."""
        return MonitorWindows(lay["dt"], lay["reference_samples"], lay["monitored"], lay["t_mon"])

    # ---- features ---------------------------------------------------------------------------
    def window_features(self, data: Measurements, lay: dict) -> np.ndarray:
        """(k, nw, F) float64 window features of every trial (see the module doc)."""
        return window_features(data, lay, self.block_s, self.features)

    def _features_chunked(self, data: Measurements, lay: dict) -> np.ndarray:
        return np.concatenate([self.window_features(data.select(np.arange(i, min(i + CHUNK_TRIALS, data.n_trials))), lay)
                               for i in range(0, data.n_trials, CHUNK_TRIALS)], axis=0)

    # ---- network ----------------------------------------------------------------------------
    def _forward(self, feats: np.ndarray):
        """(log-probabilities (k, nw, 4), size output (k, nw)) of raw features, float64."""
        return forward(self.net_, feats, self.feature_mean_, self.feature_std_)

    def _window_outputs(self, data: Measurements, lay: dict) -> dict:
        """Per window: probabilities, smoothed probabilities, smoothed log-odds and size."""
        feats = self.window_features(data, lay)
        ok = np.isfinite(feats).all(axis=(1, 2))
        logp, size = self._forward(feats)
        prob = np.exp(logp)
        sm = lay["smooth_n"]
        log_pbar = log_moving_mean(logp, sm)
        pbar = np.exp(log_pbar)
        sbar = moving_average(size[:, :, None], sm)[:, :, 0]
        q = logsumexp(log_pbar[:, :, 1:], axis=-1) - log_pbar[:, :, 0]
        bad = ~ok
        for a in (prob, pbar):
            a[bad] = np.nan
        q[bad] = np.nan
        sbar[bad] = np.nan
        return {"prob": prob, "pbar": pbar, "q": q, "size": sbar, "ok": ok}

    # ---- fit --------------------------------------------------------------------------------
    def _training_windows(self, batch, lay: dict):
        """(features (N, F), class (N,), size target (N,), faulty (N,)) of a labelled batch:
        monitored windows whose samples all carry one label."""
        feats = self._features_chunked(batch.measurements(), lay)
        label = np.asarray(batch.label)
        first = label[:, lay["starts"]]
        last = label[:, lay["ends"] - 1]
        use = (first == last) & lay["window_monitored"][None, :] & np.isfinite(feats).all(axis=-1)
        coef = batch.trials["coefficient_m3pspa"].to_numpy(dtype=np.float64)
        with np.errstate(divide="ignore"):
            s = np.where(coef > 0, np.log10(np.where(coef > 0, coef, 1.0) / SIZE_UNIT), 0.0)
        y = last[use].astype(np.int64)
        size = np.broadcast_to(s[:, None], use.shape)[use]
        return feats[use], y, size, y > 0

    def _train(self, training, validation, lay: dict) -> None:
        log = _log if self.verbose else (lambda m: None)
        t0 = time.perf_counter()
        xt, yt, st, ft = self._training_windows(training, lay)
        xv, yv, sv, fv = self._training_windows(validation, lay)
        if xt.shape[0] == 0 or xv.shape[0] == 0:
            raise ValueError("no usable training or validation window (trials too short?)")
        present = np.unique(yt)
        if present.size < N_CLASSES:
            raise ValueError(f"training windows hold only classes {present.tolist()}; need all 4")
        mean = xt.mean(axis=0)
        std = xt.std(axis=0)
        self.feature_mean_ = mean
        self.feature_std_ = np.where(std > 0, std, 1.0)
        self.n_features_ = int(xt.shape[1])
        log(f"{self.name}: {xt.shape[0]} training and {xv.shape[0]} validation windows of "
            f"{self.n_features_} features ({time.perf_counter() - t0:.1f} s)")

        def standardised(x, y, s, f):
            return (((x - self.feature_mean_) / self.feature_std_).astype(np.float32), y,
                    s.astype(np.float32), f)

        net, epochs_run, best_epoch, best = train_network(
            standardised(xt, yt, st, ft), standardised(xv, yv, sv, fv), self.hidden, self.lr,
            self.weight_decay, self.batch_size, self.size_weight, self.seed, self.epochs,
            self.patience, log, self.name, t0)
        self.net_ = net
        self.epochs_run_ = epochs_run  # diagnostics of this fit (not part of the state)
        self.train_s_ = time.perf_counter() - t0
        self.best_epoch_ = best_epoch
        self.best_validation_loss_ = best

    def _calibrate(self, calibration: Measurements, lay: dict) -> None:
        """The threshold from the HEALTHY calibration trials only (see the module doc)."""
        excursions = self.calibration_excursions(calibration, lay)
        if not np.isfinite(excursions.peak).any():
            raise RuntimeError(f"{self.name}: no calibration trial with a finite statistic")
        self.decision_ = copy.deepcopy(self.decision).calibrate(excursions,
                                                                self.monitor_windows(lay))

    @property
    def threshold_probability_(self) -> float:
        """sigmoid(lambda): the threshold on the smoothed P(not healthy)."""
        lam = self.decision_.threshold_
        return float(1.0 / (1.0 + math.exp(-lam))) if lam > -700 else 0.0

    def calibration_excursions(self, data: Measurements, lay: dict | None = None) -> Excursions:
        """Per trial, the excursions over the monitored samples of the held log-odds q
        (`ScoreThreshold.excursions`: its counted runs at every threshold, its maximum M as
        ``.peak``; a trial with a non-finite measurement left out)."""
        lay = lay if lay is not None else self.layout(data.t_s, data.n_samples)
        win = self.monitor_windows(lay)
        parts = []
        for i in range(0, data.n_trials, CHUNK_TRIALS):
            part = data.select(np.arange(i, min(i + CHUNK_TRIALS, data.n_trials)))
            w = self._window_outputs(part, lay)
            q = w["q"][:, lay["sample_window"]]
            parts.append(self.decision.excursions(q, win, w["ok"]))
        return Excursions.concat(parts)

    def fit(self, calibration: Measurements, plant=None, training=None, validation=None):
        """Train on `training` (early stopping on `validation`), then calibrate the threshold on
        the healthy `calibration` trials. `plant` is not used (the MLP has no plant model)."""
        if training is None or validation is None:
            raise ValueError(f"{self.name} is supervised: fit needs training and validation trials")
        self._validate()
        torch = torch_module()
        lay = self.layout(training.t_s, training.n_samples)
        threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
        torch.set_num_threads(int(self.n_threads))
        torch.use_deterministic_algorithms(True)
        try:
            self._train(training, validation, lay)
            self.dt_s_ = lay["dt"]
            self.calibrate(calibration)
        finally:
            torch.set_num_threads(threads)
            torch.use_deterministic_algorithms(deterministic)
        return self

    def calibrate(self, calibration: Measurements) -> "MLPDetector":
        """(Re)set the alarm threshold from HEALTHY calibration trials, keeping the network
        (`fit` calls it; also to re-calibrate a trained model on another scenario)."""
        if not hasattr(self, "net_"):
            raise RuntimeError(f"{self.name}.calibrate before the network is trained")
        t0 = time.perf_counter()
        lay = self.layout(calibration.t_s, calibration.n_samples)
        self._check_dt(lay["dt"])
        self._calibrate(calibration, lay)
        self.calibrate_s_ = time.perf_counter() - t0
        if self.verbose:
            rule = self.decision_
            _log(f"{self.name}: threshold P(not healthy) > {self.threshold_probability_:.4g} "
                 f"(log-odds {rule.threshold_:.3f}, {rule.calibration_method_}) from "
                 f"{rule.n_calibration_} healthy calibration trials "
                 f"({time.perf_counter() - t0:.1f} s)")
        return self

    def _check_dt(self, dt: float) -> None:
        if not math.isclose(dt, self.dt_s_, rel_tol=1e-6):
            raise ValueError(f"sample period {dt:g} s differs from the training's {self.dt_s_:g} s")

    # ---- run --------------------------------------------------------------------------------
    def run(self, data: Measurements) -> Detections:
        """Detections on ``data``; a non-finite sample is held over (`methods.bad_samples`)."""
        if not hasattr(self, "decision_"):
            raise RuntimeError(f"{self.name}.run before fit")
        skipped = ~(np.isfinite(data.u_v) & np.isfinite(data.x_m) & np.isfinite(data.p1_pa)
                    & np.isfinite(data.p2_pa))
        if not skipped.any():
            return self._run(data)
        d = self._run(hold_measurements(data, skipped))
        keep = ~skipped
        return dataclasses.replace(
            d, alarm=hold_last(d.alarm, keep, False), isolated=hold_last(d.isolated, keep, -1),
            statistic=hold_last(d.statistic, keep, np.nan), bad_sample=skipped)

    def _run(self, data: Measurements) -> Detections:
        lay = self.layout(data.t_s, data.n_samples)
        rule, win = self.decision_, self.monitor_windows(lay)
        self._check_dt(lay["dt"])
        k, n = data.n_trials, data.n_samples
        residual = np.empty((k, n, N_CLASSES), dtype=np.float32)
        statistic = np.empty((k, n, 2 + N_CLASSES - 1), dtype=np.float32)
        alarm = np.zeros((k, n), dtype=bool)
        isolated = np.full((k, n), NO_DECISION, dtype=np.int8)
        size = np.empty(k)
        score = np.empty(k)
        status = np.empty(k, dtype=object)
        lam_p = self.threshold_probability_
        sw = lay["sample_window"]
        for i in range(0, k, CHUNK_TRIALS):
            sl = slice(i, min(i + CHUNK_TRIALS, k))
            w = self._window_outputs(data.select(np.arange(sl.start, sl.stop)), lay)
            q = w["q"][:, sw]
            a = rule.alarm(q, win)
            alarm[sl] = a
            iso = (w["pbar"][:, :, 1:].argmax(axis=-1) + 1).astype(np.int8)[:, sw]
            isolated[sl] = np.where(a, iso, NO_DECISION)
            residual[sl] = w["prob"][:, sw]
            pbar = w["pbar"][:, sw]
            statistic[sl, :, 0] = 1.0 - pbar[:, :, 0]
            statistic[sl, :, 1] = w["size"][:, sw]
            statistic[sl, :, 2:] = pbar[:, :, 1:]
            peak = rule.peaks(q, win)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                score[sl] = np.where(w["ok"], 1.0 / (1.0 + np.exp(-peak)) / lam_p, np.nan)
                size[sl] = SIZE_UNIT * 10.0 ** w["size"][:, -1]
            status[sl] = np.where(w["ok"], "ok", "error")
        return Detections(residual=residual, statistic=statistic, alarm=alarm, isolated=isolated,
                          fault_size_indicator=size, status=status, score=score,
                          estimates={}, estimated_leak_lpm=np.full(k, np.nan), threshold=None)

    # ---- state ------------------------------------------------------------------------------
    def state(self) -> dict:
        """Weights (``w.<name>``) as numpy arrays, the standardisation and the calibration."""
        if not hasattr(self, "decision_"):
            raise RuntimeError(f"{self.name} is not fitted")
        out = {f"w.{k}": v.detach().cpu().numpy().copy() for k, v in self.net_.state_dict().items()}
        out.update({name: np.array(getattr(self, name)) for name in self._FITTED})
        out.update({f"decision.{k}": v for k, v in self.decision_.state().items()})
        return out

    def _set_state(self, state: dict) -> None:
        torch = torch_module()
        for name in self._FITTED:
            v = np.asarray(state[name])
            setattr(self, name, v.item() if v.ndim == 0 else v.astype(np.float64).copy())
        for name in ("n_features_", "best_epoch_"):
            setattr(self, name, int(getattr(self, name)))
        rule = self.decision
        self.decision_ = type(rule).from_state(
            rule.get_params(),
            {k[len("decision."):]: v for k, v in state.items() if k.startswith("decision.")})
        net = build_network(self.n_features_, self.hidden)
        weights = {k[2:]: torch.from_numpy(np.array(v, dtype=np.float32))
                   for k, v in state.items() if k.startswith("w.")}
        net.load_state_dict(weights, strict=True)
        net.eval()
        self.net_ = net
