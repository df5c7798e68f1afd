"""Training and validation trials of a supervised method, from its YAML's `training:` keys.

`training_specs(job, cache) -> (training, validation)`, two `TrialBatch`es simulated from the
job's healthy scenario (plant, input, sensors, variability) with one step, laminar leak per
faulty trial:

- seeds: trial i of the training split is trial i of ROLE_TRAINING (3), of the validation split
  trial i of ROLE_VALIDATION (4) (`benchmark.protocol`), so both are disjoint from the
  calibration (1) and evaluation (2, 5) trials by construction;
- kinds balanced, healthy trials included: trial i has kind ``KINDS[i % 4]`` (none,
  external_1, external_2, internal);
- leak coefficient log-uniform in ``coefficient_range`` = [lo, hi] factors times the kind's
  Table 2 *low* level (``levels.low`` of ``conf/fault/<kind>.yaml``), onset uniform in
  ``onset_range_s``, both drawn from the trial's own stream
  ``datasets.simulator.draw_stream`` (``SeedSequence([seed, role, i, 99])`` in the dev split;
  the simulator's own streams are ``SeedSequence([seed, role, i]).spawn(3)``, so the draw
  touches neither noise nor deviations).

The batches depend only on the job's seed, healthy scenario and method config (plus the Table 2
levels), never on the fault being evaluated, so one fitted model serves every fault case (the
fit cache of `benchmark.fitted` is keyed by exactly those). Keys (``method.training.*``):

    trials              training trials (>= 4: one of each kind)
    validation_trials   validation trials (>= 4)
    coefficient_range   [lo, hi] factors of each kind's Table 2 low level, 0 < lo <= hi
    onset_range_s       [lo, hi] onset times (s): 0 <= lo <= hi < scenario.duration_s, and
                        lo >= the end of the method's ``reference_s`` when it has one (the
                        reference window must be healthy)
"""
from __future__ import annotations

import dataclasses
import math
import sys
from functools import lru_cache
from pathlib import Path

from omegaconf import OmegaConf

from benchmark.progress import bar
from benchmark.protocol import ROLE_NAMES, ROLE_TRAINING, ROLE_VALIDATION
from datasets.batch import TrialBatch
from datasets.errors import ConfigError
from datasets.faults import KINDS, Leak
from datasets.simulator import DRAW_STREAM, draw_stream, simulate

__all__ = ["CONF_DIR", "DRAW_STREAM", "split", "table2_low_levels", "training_config",
           "TRAINING_KEYS", "training_specs", "trial_draw", "trial_scenario"]

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
TRAINING_KEYS = ("trials", "validation_trials", "coefficient_range", "onset_range_s")


@lru_cache(maxsize=None)
def table2_low_levels() -> dict:
    """{kind: Table 2 low coefficient (m^3/(s Pa))} read from conf/fault/<kind>.yaml."""
    out = {}
    for kind in KINDS[1:]:
        path = CONF_DIR / "fault" / f"{kind}.yaml"
        cfg = OmegaConf.to_container(OmegaConf.load(path))
        try:
            out[kind] = float(cfg["levels"]["low"])
        except (KeyError, TypeError, ValueError):
            raise ConfigError(f"{path.name}: levels.low", cfg.get("levels"), "must be a number") from None
    return out


def _pair(key, value, ok, why):
    if (isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                   for v in value)):
        raise ConfigError(key, value, "must be a pair [lo, hi] of finite numbers")
    lo, hi = float(value[0]), float(value[1])
    if not (lo <= hi and ok(lo, hi)):
        raise ConfigError(key, list(value), why)
    return lo, hi


def training_config(job) -> dict:
    """The validated `training:` keys of the job's method (ConfigError names the bad key)."""
    method = job.method or {}
    cfg = method.get("training")
    if not isinstance(cfg, dict):
        raise ConfigError("method.training", cfg, "a supervised method needs its training: keys")
    for k in cfg:
        if k not in TRAINING_KEYS:
            raise ConfigError(f"method.training.{k}", cfg[k], "unknown training key")
    for k in TRAINING_KEYS:
        if k not in cfg:
            raise ConfigError(f"method.training.{k}", None, "is required")
    for k in ("trials", "validation_trials"):
        v = cfg[k]
        if isinstance(v, bool) or not isinstance(v, int) or v < 4:
            raise ConfigError(f"method.training.{k}", v, "must be an integer >= 4 (one trial of each kind)")
    coef = _pair("method.training.coefficient_range", cfg["coefficient_range"],
                 lambda lo, hi: lo > 0, "must satisfy 0 < lo <= hi")
    duration = job.calibration.duration_s
    onset = _pair("method.training.onset_range_s", cfg["onset_range_s"],
                  lambda lo, hi: lo >= 0 and hi < duration,
                  f"must satisfy 0 <= lo <= hi < scenario.duration_s={duration:g}")
    ref = (job.decision or {}).get("reference_s")  # the window its score rule takes
    if ref is not None and onset[0] < float(ref[1]):
        raise ConfigError("method.training.onset_range_s", list(cfg["onset_range_s"]),
                          f"must start at or after the end of decision.reference_s={list(ref)}")
    return {"trials": cfg["trials"], "validation_trials": cfg["validation_trials"],
            "coefficient_range": coef, "onset_range_s": onset}


def trial_draw(seed: int, role: int, index: int, kind: str, coefficient_range, onset_range_s,
               split: str = "dev"):
    """(coefficient m^3/(s Pa), onset s) of one faulty trial, from its own seed stream
    (`datasets.simulator.draw_stream`, the stream an evaluation trial's onset range draws from)."""
    rng = draw_stream(seed, role, index, split)
    lo, hi = coefficient_range
    factor = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    onset = float(rng.uniform(*onset_range_s))
    return factor * table2_low_levels()[kind], onset


def trial_scenario(job, role: int, index: int, cfg: dict):
    """The scenario of trial `index` of `role`: the healthy scenario, or it with one leak."""
    kind = KINDS[index % len(KINDS)]
    if kind == "none":
        return job.calibration
    coefficient, onset = trial_draw(job.seed, role, index, kind, cfg["coefficient_range"],
                                    cfg["onset_range_s"], job.split)
    leak = Leak(kind=kind, coefficient_m3pspa=coefficient, onset_s=onset)
    return dataclasses.replace(job.calibration, leaks=(leak,))


def split(job, cache, role: int, n: int, cfg: dict, progress: bool = False) -> TrialBatch:
    """Trials 0..n-1 of `role`, each simulated (or loaded from `cache`) on its own scenario;
    ``progress``: a bar over them on stderr."""
    healthy = [i for i in range(n) if KINDS[i % len(KINDS)] == "none"]
    parts = {}
    with bar(n, f"{ROLE_NAMES.get(role, role)} trials", enabled=progress) as shown:
        if healthy:  # one call for the healthy trials (they share a scenario)
            hb = simulate(job.calibration, job.seed, role, healthy, cache=cache, split=job.split)
            parts.update({i: hb.select(j) for j, i in enumerate(healthy)})
            shown.update(len(healthy))
        for i in range(n):
            if i not in parts:
                parts[i] = simulate(trial_scenario(job, role, i, cfg), job.seed, role, [i], cache=cache,
                                    split=job.split)
                shown.update(1)
    return TrialBatch.concat([parts[i] for i in range(n)])


def training_specs(job, cache):
    """(training, validation) TrialBatches of the job's supervised method (see module doc)."""
    cfg = training_config(job)
    progress = getattr(job, "progress", True)
    log = (lambda m: print(m, file=sys.stderr, flush=True)) if progress else (lambda m: None)
    log(f"simulating {cfg['trials']} training and {cfg['validation_trials']} validation trials "
        f"(coefficients {cfg['coefficient_range'][0]:g}-{cfg['coefficient_range'][1]:g} x Table 2 "
        f"low, onsets {cfg['onset_range_s'][0]:g}-{cfg['onset_range_s'][1]:g} s)")
    training = split(job, cache, ROLE_TRAINING, cfg["trials"], cfg, progress)
    validation = split(job, cache, ROLE_VALIDATION, cfg["validation_trials"], cfg, progress)
    return training, validation
