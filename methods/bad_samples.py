"""Bad samples: a non-finite or physically impossible measured sample, and what a detector does
with one. The same policy holds in a detector's `run` on a batch and in its stream
(`methods.streaming`), so that the two stay identical.

Definition (`datasets.sample_bounds`, on the detector's own nominal plant): any of u_v, x_m,
p1_pa, p2_pa not finite; a pressure outside [-1e5 Pa, 1.5 ps]; the position outside the stroke
by more than 10 % of it; |u| above 11 V (the amplifier's 10 V and 10 %). A stream also counts a
line whose time is not finite.

Policy: the sample is skipped.

1. The generator makes no measurement update at it and predicts through it with the input of
   the last good sample held (`skip_measurements`: its x, p1, p2 become NaN, which every
   per-sample step reads as "no measurement"; an ARX model also holds the position and takes
   its own prediction as the missing pressure). Its residual is NaN; the trial's status is
   not affected.
2. The decision rule holds its state: it never sees the sample (`apply_holding` applies it to
   each trial's good samples only, with their own times), and the alarm, the isolated kind and
   the statistic at a bad sample are those of the last good sample (`hold_last`).
3. Before a trial's first good sample nothing runs: the generator starts at that sample as if
   the trial began there (`generator_outputs`); until then there is no alarm, no decision and
   a NaN statistic. A trial with no good sample raises no alarm.

A trial whose reference window holds no good sample cannot be compared with its own healthy
level: it raises no alarm (the batch gives it a NaN statistic).
"""
from __future__ import annotations

import numpy as np

from datasets.batch import Measurements
from datasets.errors import ConfigError
from datasets.sample_bounds import bad_sample_mask, sample_bounds

__all__ = ["apply_holding", "bad_samples", "generator_outputs", "hold_last", "skip_measurements"]


def bad_samples(plant, data: Measurements) -> np.ndarray:
    """(k, n) bool: the bad samples of ``data`` against the bounds of the nominal ``plant``."""
    return bad_sample_mask(sample_bounds(plant), data.u_v, data.x_m, data.p1_pa, data.p2_pa)


def hold_last(a, keep, before=None) -> np.ndarray:
    """``a`` (k, n, ...) with each sample j of a trial where ``keep`` (k, n) is False replaced
    by the trial's last kept sample before it; samples before a trial's first kept one take
    ``before`` (None: left as they are). A new array; ``a`` where every sample is kept."""
    a = np.asarray(a)
    keep = np.asarray(keep, dtype=bool)
    if keep.all():
        return a
    idx = np.where(keep, np.arange(keep.shape[1])[None, :], 0)
    np.maximum.accumulate(idx, axis=1, out=idx)
    out = np.take_along_axis(a, idx.reshape(idx.shape + (1,) * (a.ndim - 2)), axis=1)
    if before is not None:
        out[~np.logical_or.accumulate(keep, axis=1)] = before
    return out


def skip_measurements(data: Measurements, bad) -> Measurements:
    """``data`` with every bad sample marked as not measured: x_m, p1_pa, p2_pa NaN there and
    u_v the last good sample's (policy 1 of the module doc)."""
    def nan_at_bad(a):
        a = np.array(a, dtype=np.result_type(a, np.float32))
        a[bad] = np.nan
        return a

    return Measurements(data.t_s, data.dt_s, hold_last(data.u_v, ~bad), nan_at_bad(data.x_m),
                        nan_at_bad(data.p1_pa), nan_at_bad(data.p2_pa))


def _fill_value(a):
    kind = np.asarray(a).dtype.kind
    return np.nan if kind in "fc" else ("ok" if kind == "O" else 0)


def _place(template, parts, k, n):
    """The outputs of several calls assembled over k trials of n samples: ``parts`` is a list of
    (trial indices, first sample, output) whose outputs share ``template``'s structure (a
    tuple or dict of arrays, nested; an array of ndim >= 2 is over (trials, samples, ...), of
    ndim 1 over trials). Samples before a part's first sample get NaN (0, False or 'ok')."""
    if isinstance(template, dict):
        return {key: _place(v, [(i, s, o[key]) for i, s, o in parts], k, n)
                for key, v in template.items()}
    if isinstance(template, tuple):
        return tuple(_place(v, [(i, s, o[j]) for i, s, o in parts], k, n)
                     for j, v in enumerate(template))
    template = np.asarray(template)
    shape = (k,) if template.ndim == 1 else (k, n) + template.shape[2:]
    out = np.full(shape, _fill_value(template), dtype=template.dtype)
    for idx, start, o in parts:
        if template.ndim == 1:
            out[idx] = o
        else:
            out[idx, start:] = o
    return out


def generator_outputs(fn, data: Measurements, bad):
    """``fn(data)`` (a generator's outputs, a tuple or dict of arrays over trials and samples)
    with each trial started at its first good sample (policy 3): the trials that start at
    sample 0 in one call, each other trial in a call of its own on its samples from its first
    good one; a trial with no good sample keeps the fill values of `_place` (and status 'ok').
    ``data`` is already `skip_measurements`' and ``bad`` (k, n) its bad samples."""
    k, n = bad.shape
    first = np.argmax(~bad, axis=1)
    empty = bad.all(axis=1)
    at_zero = (first == 0) & ~empty
    if at_zero.all():
        return fn(data)
    parts = []
    if at_zero.any():
        idx = np.flatnonzero(at_zero)
        parts.append((idx, 0, fn(data.select(idx))))
    for i in np.flatnonzero(~at_zero & ~empty):
        s = int(first[i])
        sub = Measurements(data.t_s[s:], data.dt_s, data.u_v[i:i + 1, s:], data.x_m[i:i + 1, s:],
                           data.p1_pa[i:i + 1, s:], data.p2_pa[i:i + 1, s:])
        parts.append((np.array([i]), s, fn(sub)))
    if not parts:  # no trial has a good sample: the structure from a call, then the fills
        parts = [(np.zeros(0, dtype=int), 0, fn(data.select([0])))]
    return _place(parts[0][2], parts, k, n)


def _apply_pair(rule, residual, t_s, context):
    """``rule.apply`` on one trial, given as a block of two copies of it (numpy sums some
    reference levels pairwise on a block of one trial, sequentially on more: a block of two
    gives the arithmetic of an evaluation's blocks and of the stream)."""
    res = np.concatenate([residual, residual])
    ctx = None if context is None else {key: np.concatenate([v, v]) for key, v in context.items()}
    return rule.apply(res, t_s) if ctx is None else rule.apply(res, t_s, context=ctx)


def apply_holding(rule, residual, t_s, bad, context=None):
    """``rule.apply`` (a fitted `methods.decision` rule) on ``residual (k, n, c)`` at ``t_s``,
    each trial with bad samples (``bad (k, n)``) on its good samples only, its outputs then
    held over its bad samples (policy 2): a `DecisionOutput` over all k trials. ``context``
    as the rule's `apply` takes it (None: not passed)."""
    k, n = bad.shape
    t_s = np.asarray(t_s)
    clean = ~bad.any(axis=1)

    def call(res, t, ctx):
        return rule.apply(res, t) if ctx is None else rule.apply(res, t, context=ctx)

    def sub(ctx, i, cols=slice(None)):
        return None if ctx is None else {key: v[i][:, cols] for key, v in ctx.items()}

    parts = []
    if clean.any():
        idx = np.flatnonzero(clean)
        if idx.size == 1:
            o = _apply_pair(rule, residual[idx], t_s, sub(context, idx))
            parts.append((idx, None, o, 0))
        else:
            parts.append((idx, None, call(residual[idx], t_s, sub(context, idx)), None))
    for i in np.flatnonzero(~clean):
        good = ~bad[i]
        try:
            o = _apply_pair(rule, residual[i:i + 1][:, good], t_s[good],
                            sub(context, slice(i, i + 1), good))
        except (ConfigError, ValueError):
            o = None  # no good sample in the reference window (or too few monitored)
        parts.append((np.array([i]), good, o, 0))
    template = next((o for _, _, o, _ in parts if o is not None), None)
    if template is None:  # no trial could be decided
        return _undecided(rule, residual, k, n)
    c = template.statistic.shape[2]
    statistic = np.full((k, n, c), np.nan, dtype=template.statistic.dtype)
    alarm = np.zeros((k, n), dtype=bool)
    isolated = np.full((k, n), -1, dtype=np.int8)
    size = np.full(k, np.nan)
    score = np.full(k, np.nan)
    reference = np.full((k, template.reference.shape[1]), np.nan)
    for idx, good, o, row in parts:
        if o is None:
            continue
        take = slice(None) if row is None else slice(row, row + 1)
        if good is None:
            statistic[idx], alarm[idx], isolated[idx] = (o.statistic[take], o.alarm[take],
                                                         o.isolated[take])
        else:
            i = idx[0]
            statistic[i, good], alarm[i, good], isolated[i, good] = (
                o.statistic[row], o.alarm[row], o.isolated[row])
            statistic[i] = hold_last(statistic[i:i + 1], good[None, :], np.nan)[0]
            alarm[i] = hold_last(alarm[i:i + 1], good[None, :], False)[0]
            isolated[i] = hold_last(isolated[i:i + 1], good[None, :], -1)[0]
        size[idx] = o.fault_size_indicator[take]
        score[idx] = o.score[take]
        reference[idx] = o.reference[take]
    return type(template)(statistic=statistic, alarm=alarm, isolated=isolated,
                          fault_size_indicator=size, score=score, threshold=template.threshold,
                          reference=reference)


def _undecided(rule, residual, k, n):
    # here, not at the top: methods.base imports this module, and the rules' package is heavy
    from methods.decision.base import DecisionOutput

    c = residual.shape[2]
    threshold = np.asarray(getattr(rule, "per_channel_threshold_", np.full(c, np.nan)), float)
    return DecisionOutput(statistic=np.full((k, n, c), np.nan), alarm=np.zeros((k, n), bool),
                          isolated=np.full((k, n), -1, np.int8), fault_size_indicator=np.full(k, np.nan),
                          score=np.full(k, np.nan), threshold=threshold,
                          reference=np.full((k, c), np.nan))
