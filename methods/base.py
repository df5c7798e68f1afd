"""The Detector API shared by every method, and the base class of residual methods.

A detector is fitted on healthy calibration trials (and, if `supervised`, on labelled training
and validation trials) and then turns `Measurements` into `Detections`. Residual methods are a
residual generator plus a decision rule from `methods.decision`; they subclass
`ResidualDetector` and implement only `residuals`.
"""
from __future__ import annotations

import copy
import hashlib
import inspect
from collections import OrderedDict

from dataclasses import dataclass, field, fields, replace
from typing import Protocol, runtime_checkable

import numpy as np

from datasets.batch import Measurements, TrialBatch
from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.bad_samples import (apply_holding, bad_samples, generator_outputs, hold_measurements,
                                 skip_measurements)
from methods.decision.excursions import Excursions

__all__ = ["STATUS", "CALIBRATION_BLOCK", "CALIBRATION_MEMO_ENTRIES", "CHUNK_TRIALS", "MEMO_ENTRIES", "Detections",
           "Detector", "BaseDetector", "ResidualDetector", "ScorerDetector"]

STATUS = ("ok", "diverged", "error")
CHUNK_TRIALS = 64  # trials per residual-generator call: bounds memory on long calibrations
MEMO_ENTRIES = 4  # residual sets kept per process (evaluation sets)
# calibration inputs of a rule's fit kept per process: a sweep that fits several rules on one
# method's calibration runs its generator once; each entry is the set's float32 residuals
CALIBRATION_MEMO_ENTRIES = 2
# trials per generator call on a calibration set: its float64 temporaries beside the set's
# float32 residuals are what bounds a long calibration's memory (a generator's output for a
# trial does not depend on the other trials of its call, so the block changes no number)
CALIBRATION_BLOCK = 32
_RESIDUAL_MEMO: "OrderedDict" = OrderedDict()
_CALIBRATION_MEMO: "OrderedDict" = OrderedDict()


@dataclass
class Detections:
    """What a detector says about a batch of k trials of n samples.

    residual (k, n, c)   the residual channels (Pa for pressure residuals)
    statistic (k, n, c)  the decision statistic per channel (e.g. moving average of |e|, Pa)
    alarm (k, n) bool    raw alarm (the metrics count an alarm once it holds `metrics.hold_s`)
    isolated (k, n) int8 -1 where no decision, else the isolated label code
    fault_size_indicator (k,)  the method's own measure of leak size (units in its docstring)
    status (k,)          'ok' | 'diverged' | 'error'
    score (k,)           one number per trial for AUROC (peak statistic over its threshold)
    estimates            name -> (k, n) arrays for figures (e.g. estimated pressures)
    estimated_leak_lpm (k,) estimated mean leak flow (L/min), NaN where the method gives none
    estimated_fault_size (k,)  the size of the fault the method reports, in that fault's own
                         unit (trials.csv's fault_size_unit: L/min for a leak, Pa, m, or 1 for a
                         fraction); NaN where it gives none; None for a method that sizes no
                         fault
    bad_sample (k, n) bool  the bad samples it skipped (`methods.bad_samples`); None if none
    """

    residual: np.ndarray
    statistic: np.ndarray
    alarm: np.ndarray
    isolated: np.ndarray
    fault_size_indicator: np.ndarray
    status: np.ndarray
    score: np.ndarray | None = None
    estimates: dict = field(default_factory=dict)
    estimated_leak_lpm: np.ndarray | None = None
    threshold: np.ndarray | None = None  # (c,) per-channel alarm level on `statistic`, for figures
    bad_sample: np.ndarray | None = None  # (k, n) bool: the skipped samples (`methods.bad_samples`)
    estimated_fault_size: np.ndarray | None = None  # (k,): in the reported fault's own unit

    def select(self, idx) -> "Detections":
        """The detections of trials ``idx`` (as `datasets.batch.TrialBatch.select`): every
        field indexed by trial along its first axis, ``estimates`` each of its arrays; the
        per-channel ``threshold`` is the batch's, kept whole."""
        idx = np.atleast_1d(np.asarray(idx))

        def part(name, a):
            if a is None or name == "threshold":
                return a
            if name == "estimates":
                return {k: np.asarray(v)[idx] for k, v in a.items()}
            return np.asarray(a)[idx]

        return replace(self, **{f.name: part(f.name, getattr(self, f.name)) for f in fields(self)})


@runtime_checkable
class Detector(Protocol):
    name: str
    supervised: bool

    def fit(self, calibration: Measurements, plant: PlantParams,
            training: TrialBatch | None = None,
            validation: TrialBatch | None = None) -> "Detector": ...

    def run(self, data: Measurements) -> Detections: ...

    def state(self) -> dict: ...

    @classmethod
    def from_state(cls, params: dict, state: dict) -> "Detector": ...


class BaseDetector:
    """scikit-learn conventions: constructor keywords stored unchanged, `get_params`, `fit` -> self."""

    name = "base"
    supervised = False

    def get_params(self) -> dict:
        sig = inspect.signature(type(self).__init__)
        return {p: getattr(self, p) for p in sig.parameters if p != "self"}

    def state(self) -> dict:
        """Fitted state: a flat dict of numpy arrays and scalars (no pickle)."""
        raise NotImplementedError

    def _set_state(self, state: dict) -> None:
        raise NotImplementedError

    @classmethod
    def from_state(cls, params: dict, state: dict):
        det = cls(**params)
        det._set_state(state)
        return det


class ScorerDetector(BaseDetector):
    """A detector that decides on its own score with a calibrated rule (`decision_`, fitted
    from the `decision` keyword) and the plant it was built on (`plant_`): its fitted state is
    the plant's parameters, the rule's state and the count of calibration trials that ran
    clean (`n_calibration_ok_`). `_rule_params` gives the keywords the fitted rule is rebuilt
    with (the `decision` rule's own, unless a subclass sets some of them itself)."""

    def _rule_params(self) -> dict:
        return self.decision.get_params()

    def _calibrate(self, calibration: Measurements, rule, score_of):
        """Calibrate ``rule`` (the fit's copy of the decision rule) on the HEALTHY calibration
        trials, CHUNK_TRIALS at a time: ``score_of(self.filter(chunk), windows)`` gives a
        chunk's score (k, n) and the trials that count (k,) bool, and the excursions of their
        held score set the threshold. Sets ``decision_`` and ``n_calibration_ok_`` (the trials
        whose filter stayed ok); returns self. RuntimeError when no trial counts."""
        win = rule.windows(calibration.t_s)
        parts, n_ok = [], 0
        for i in range(0, calibration.n_trials, CHUNK_TRIALS):
            out = self.filter(calibration.select(np.arange(i, min(i + CHUNK_TRIALS,
                                                                   calibration.n_trials))))
            score, ok = score_of(out, win)
            n_ok += int((out["status"] == 0).sum())
            parts.append(rule.excursions(score, win, ok))
        excursions = Excursions.concat(parts)
        if not np.isfinite(excursions.peak).any():
            raise RuntimeError(f"{self.name}: every calibration trial diverged; cannot calibrate")
        self.decision_ = rule.calibrate(excursions, win)
        self.n_calibration_ok_ = n_ok
        return self

    def state(self) -> dict:
        if not hasattr(self, "decision_"):
            raise RuntimeError(f"{self.name} is not fitted")
        out = {f"plant.{k}": v for k, v in self.plant_.to_dict().items()}
        out.update({f"decision.{k}": v for k, v in self.decision_.state().items()})
        out["n_calibration_ok"] = np.array(self.n_calibration_ok_)
        return out

    def _set_state(self, state: dict) -> None:
        def part(prefix):
            return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}

        self.plant_ = PlantParams.from_mapping(
            {k: (str(v) if k == "name" else float(v)) for k, v in part("plant.").items()})
        self.decision_ = type(self.decision).from_state(self._rule_params(), part("decision."))
        self.n_calibration_ok_ = int(state["n_calibration_ok"])


def _rule_name(rule) -> str:
    return getattr(rule, "name", type(rule).__name__)


def _joined(chunks) -> np.ndarray:
    """The chunks' arrays joined along the trials (axis 0), C-contiguous: a single chunk is
    returned as it is when already contiguous (a copy of it would change no value and cost a
    pass over the whole set), else copied as `np.concatenate` would."""
    if len(chunks) == 1:
        return np.ascontiguousarray(chunks[0])
    return np.concatenate(chunks, axis=0)


class ResidualDetector(BaseDetector):
    """A residual generator plus a decision rule (`decision`, a `methods.decision` rule).

    Subclasses implement `residuals(data) -> (residual (k, n, c), estimates dict, status (k,))`
    and may implement `_fit_generator(calibration)` to learn the generator itself. `fit`
    calibrates the rule's thresholds on the residuals of healthy calibration trials only.

    Context: a rule may need per-sample side information beyond the residual (its ``needs``,
    keys of `methods.decision.CONTEXT`). ``context_provided`` lists what a generator can give;
    every residual method gives ``dp_sign`` = sign(p1 - p2) of the measured pressures (made
    here from the measurements). A generator that gives more (the EKF: ``nis``) lists it and
    overrides `residuals_with_context`. Assigning a rule whose needs the class cannot meet
    raises `ConfigError("decision", <rule name>, "needs ...")`, so a bad method/rule pair fails
    when the detector is built, before any calibration trial is simulated.
    """

    context_provided: tuple = ("dp_sign",)
    # whether the generator's per-sample step reads NaN x, p1, p2 as "no measurement" and
    # predicts through it; if not, it gets the last good sample again (`methods.bad_samples`)
    predicts_missing: bool = False

    def __init__(self, decision):
        self.decision = decision

    @property
    def decision(self):
        """The (unfitted) decision rule; assignment checks that its needs can be met."""
        return self.__dict__.get("_decision")

    @decision.setter
    def decision(self, rule) -> None:
        self._check_rule(rule)
        self.__dict__["_decision"] = rule

    @classmethod
    def _check_rule(cls, rule) -> None:
        if rule is None:
            return
        missing = [k for k in getattr(rule, "needs", ()) if k not in cls.context_provided]
        if missing:
            from methods.decision import CONTEXT

            what = "; ".join(f"{k}: {CONTEXT.get(k, '?')}" for k in missing)
            raise ConfigError("decision", _rule_name(rule),
                              f"needs {', '.join(missing)} ({what}), which {cls.__name__} does "
                              f"not provide (it provides {', '.join(cls.context_provided)})")

    def _context_needs(self) -> tuple:
        """The context keys the decision rule needs (what `residuals_with_context` must give)."""
        return tuple(getattr(self.decision, "needs", ()))

    def _fit_generator(self, calibration: Measurements) -> None:
        """Learn what the residual generator needs from healthy data (nothing by default)."""

    def residuals(self, data: Measurements):
        raise NotImplementedError

    def residuals_with_context(self, data: Measurements, needs=()):
        """(residual, estimates, status, context): `residuals` plus the context keys in
        ``needs`` that only the generator can make (none by default; ``dp_sign`` is added by
        `_residuals_chunked` from the measurements)."""
        return (*self.residuals(data), {})

    def _residuals_chunked(self, data: Measurements, needs=()):
        """(residual, estimates, status, context) over all trials, CHUNK_TRIALS at a time;
        context holds exactly the keys in ``needs``, each (k, n).

        Memoised per process on the generator (its class, parameters other than the decision
        rule, plant), the needs and the data's bytes: a sweep that applies several decision
        rules to one method runs the residual generator once per trial."""
        key = self._memo_key(data, tuple(needs))
        hit = _RESIDUAL_MEMO.get(key)
        if hit is not None:
            _RESIDUAL_MEMO.move_to_end(key)
            return hit
        out = self._residuals_chunked_uncached(data, needs)
        _RESIDUAL_MEMO[key] = out
        while len(_RESIDUAL_MEMO) > MEMO_ENTRIES:
            _RESIDUAL_MEMO.popitem(last=False)
        return out

    def _memo_key(self, data: Measurements, needs: tuple):
        """The memo's key of this generator's output on ``data``: the data's ``digest`` when it
        carries one (a set that names its trials exactly, e.g. a chunked calibration set, whose
        bytes are never all in memory), else a hash of its bytes."""
        h = hashlib.sha1()
        digest = getattr(data, "digest", None)
        if digest is not None:
            h.update(f"digest:{digest}".encode())
        else:
            for a in (data.t_s, data.u_v, data.x_m, data.p1_pa, data.p2_pa):
                a = np.ascontiguousarray(a)
                h.update(str((a.dtype, a.shape)).encode())
                h.update(a.data)
        params = {k: v for k, v in self.get_params().items() if k not in ("decision", "name")}
        gen = repr(sorted(self._generator_state().items(), key=lambda kv: kv[0])) \
            if hasattr(self, "plant_") else ""
        return (type(self).__qualname__, repr(sorted(params.items())),
                repr(getattr(self, "plant_", None)), hashlib.sha1(gen.encode()).hexdigest(),
                needs, h.hexdigest())

    def _residuals_chunked_uncached(self, data: Measurements, needs=()):
        needs = tuple(needs)
        gen_needs = tuple(k for k in needs if k != "dp_sign")
        k = data.n_trials
        # one chunk of an in-memory set: the set itself, not a copy of it (a chunked set,
        # `benchmark.chunked_trials`, is still read through select)
        if k <= CHUNK_TRIALS and isinstance(data, Measurements):
            parts = [self.residuals_with_context(data, gen_needs)]
        else:
            parts = [self.residuals_with_context(
                         data.select(np.arange(i, min(i + CHUNK_TRIALS, k))), gen_needs)
                     for i in range(0, k, CHUNK_TRIALS)]
        residual = _joined([p[0] for p in parts])
        estimates = {name: _joined([p[1][name] for p in parts]) for name in parts[0][1]}
        status = _joined([p[2] for p in parts])
        context = {}
        for key in gen_needs:
            if any(key not in p[3] for p in parts):
                raise ConfigError("decision", _rule_name(self.decision),
                                  f"needs {key}, which {type(self).__name__} did not give")
            context[key] = _joined([p[3][key] for p in parts])
        if "dp_sign" in needs:
            # chunked, in the measurements' own dtype: a float difference never flips its sign
            context["dp_sign"] = _joined(
                [np.sign(np.asarray(data.p1_pa[i:i + CHUNK_TRIALS])
                         - np.asarray(data.p2_pa[i:i + CHUNK_TRIALS])).astype(np.int8)
                 for i in range(0, k, CHUNK_TRIALS)])
        return residual, estimates, status, context

    def _generator_state(self) -> dict:
        """What `_fit_generator` learned, as arrays and scalars (nothing by default)."""
        return {}

    def _set_generator_state(self, state: dict) -> None:
        pass

    def state(self) -> dict:
        out = {f"plant.{k}": v for k, v in self.plant_.to_dict().items()}
        out.update({f"decision.{k}": v for k, v in self.decision_.state().items()})
        out.update({f"generator.{k}": v for k, v in self._generator_state().items()})
        out["n_calibration_ok"] = self.n_calibration_ok_
        return out

    def _set_state(self, state: dict) -> None:
        def part(prefix):
            return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}

        plant = {k: (str(v) if k == "name" else float(v)) for k, v in part("plant.").items()}
        self.plant_ = PlantParams.from_mapping(plant)
        rule = self.decision
        self.decision_ = type(rule).from_state(rule.get_params(), part("decision."))
        self._set_generator_state(part("generator."))
        self.n_calibration_ok_ = int(state["n_calibration_ok"])

    def _calibration_inputs(self, calibration: Measurements, needs: tuple):
        """(residual (k_ok, n, c) float32, context {key: (k_ok, n)}, k_ok): what the rule's fit
        takes from the healthy calibration trials whose generator stayed ok, in trial order.

        Made `CALIBRATION_BLOCK` trials at a time (`calibration.select`) and kept as float32
        only (the rule's fit input): the float64 residuals, the estimates and the measurements
        of one block at a time are all that is ever in memory beside it. Memoised per process
        (`CALIBRATION_MEMO_ENTRIES`) like `_residuals_chunked`."""
        key = self._memo_key(calibration, needs)
        hit = _CALIBRATION_MEMO.get(key)
        if hit is not None:
            _CALIBRATION_MEMO.move_to_end(key)
            return hit
        gen_needs = tuple(k for k in needs if k != "dp_sign")
        k = calibration.n_trials
        residual, context, n_ok = None, {}, 0
        for i in range(0, k, CALIBRATION_BLOCK):
            part = calibration.select(np.arange(i, min(i + CALIBRATION_BLOCK, k)))
            res, _, status, ctx = self.residuals_with_context(part, gen_needs)
            for name in gen_needs:
                if name not in ctx:
                    raise ConfigError("decision", _rule_name(self.decision),
                                      f"needs {name}, which {type(self).__name__} did not give")
            if "dp_sign" in needs:
                # in the measurements' own dtype: a float difference never flips its sign
                ctx = {**ctx, "dp_sign": np.sign(np.asarray(part.p1_pa)
                                                 - np.asarray(part.p2_pa)).astype(np.int8)}
            ok = np.asarray(status) == "ok"
            if residual is None:
                residual = np.empty((k,) + res.shape[1:], dtype=np.float32)
                context = {name: np.empty((k,) + np.shape(ctx[name])[1:],
                                          dtype=np.asarray(ctx[name]).dtype) for name in needs}
            m = int(ok.sum())
            every = m == ok.size  # the usual case: no boolean-indexed copy of the block
            residual[n_ok:n_ok + m] = res if every else res[ok]  # the cast of astype(float32)
            for name in needs:
                context[name][n_ok:n_ok + m] = ctx[name] if every else np.asarray(ctx[name])[ok]
            n_ok += m
            del res, ctx, part
        out = (residual[:n_ok], {name: v[:n_ok] for name, v in context.items()}, n_ok)
        _CALIBRATION_MEMO[key] = out
        while len(_CALIBRATION_MEMO) > CALIBRATION_MEMO_ENTRIES:
            _CALIBRATION_MEMO.popitem(last=False)
        return out

    def fit(self, calibration: Measurements, plant: PlantParams, training=None, validation=None):
        self._check_rule(self.decision)
        self.plant_ = plant
        self._fit_generator(calibration)
        needs = tuple(self._context_needs())
        residual, context, n_ok = self._calibration_inputs(calibration, needs)
        if n_ok == 0:
            raise RuntimeError(f"{self.name}: every calibration trial diverged; cannot calibrate")
        rule = copy.deepcopy(self.decision)
        if needs:  # a rule without needs is called exactly as before contexts existed
            self.decision_ = rule.fit(residual, calibration.t_s, context=context)
        else:
            self.decision_ = rule.fit(residual, calibration.t_s)
        self.n_calibration_ok_ = n_ok
        return self

    def run(self, data: Measurements) -> Detections:
        """Detections on ``data``; bad samples (`methods.bad_samples`: non-finite or physically
        impossible, on this detector's nominal plant) are skipped by the generator and held
        over by the rule, as the stream does."""
        needs = self._context_needs()
        skipped = bad_samples(self.plant_, data)
        if skipped.any():
            given = (skip_measurements if self.predicts_missing else hold_measurements)(data, skipped)
            with np.errstate(invalid="ignore"):  # dp_sign of a skipped sample: never used
                residual, estimates, status, context = generator_outputs(
                    lambda d: self._residuals_chunked(d, needs), given, skipped)
            residual = np.array(residual)
            residual[skipped] = np.nan  # policy 1: a skipped sample has no residual
            # the rule also skips what a generator cannot give a residual for on an ok trial
            # (an ARX model's samples whose regressors hold a skipped one)
            unresolved = np.isnan(residual).any(axis=2) & (status == "ok")[:, None]
            out = apply_holding(self.decision_, residual, data.t_s, skipped | unresolved,
                                context if needs else None)
        elif needs:
            residual, estimates, status, context = self._residuals_chunked(data, needs)
            out = self.decision_.apply(residual, data.t_s, context=context)
        else:
            residual, estimates, status, context = self._residuals_chunked(data, needs)
            out = self.decision_.apply(residual, data.t_s)
        bad = status != "ok"
        out.alarm[bad] = False
        out.isolated[bad] = -1
        return Detections(residual=residual, statistic=out.statistic, alarm=out.alarm,
                          isolated=out.isolated, fault_size_indicator=out.fault_size_indicator,
                          status=status, score=out.score, estimates=estimates,
                          estimated_leak_lpm=np.full(data.n_trials, np.nan),
                          threshold=out.threshold, bad_sample=skipped if skipped.any() else None)
