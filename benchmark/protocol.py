"""The evaluation protocol: which trials each job draws, from which seeds.

Seeds are `numpy.random.SeedSequence([seed, ROLE, i])` in the `dev` split and
`[seed, ROLE, i, 1]` in the `test` split (the config's `split`; see
`datasets.simulator.trial_entropy`); the roles below, and the two splits, are disjoint by
construction. Trial i of a role has the same noise and plant
deviations whatever the fault kind or level (common random numbers), so levels, kinds and methods
are compared on matched trials. Every evaluation has N faulty (role 2) and N healthy (role 5)
trials; the healthy ones are the same for every fault case and method of a sweep (paired).
Thresholds and every fitted quantity come from calibration (role 1) or training/validation
(roles 3, 4) trials only.
"""
# The version of what a score means: the metric definitions, the protocol and the simulator
# together. Every summary.json and committed table carries it; CHANGELOG.md records each change.
BENCHMARK_VERSION = "4"

__all__ = ["BENCHMARK_VERSION", "decision_windows", "ROLE_CALIBRATION", "ROLE_EVAL_FAULTY", "ROLE_EVAL_HEALTHY",
           "ROLE_NAMES", "ROLE_TRAINING", "ROLE_VALIDATION", "ROLE_VERIFICATION"]

ROLE_CALIBRATION = 1
ROLE_EVAL_FAULTY = 2
ROLE_TRAINING = 3
ROLE_VALIDATION = 4
ROLE_EVAL_HEALTHY = 5
# fresh healthy trials on which a threshold's false-alarm rate is verified: seeds that no
# calibration, training or evaluation ever draws
ROLE_VERIFICATION = 6
ROLE_NAMES = {1: "calibration", 2: "evaluation_faulty", 3: "training", 4: "validation",
              5: "evaluation_healthy", 6: "verification"}


def decision_windows(rule: dict | None) -> tuple[float, float, float, float]:
    """(warmup_s, reference start, reference end, t_monitor_s) of a `decision` config (s).

    t_monitor = max(warm-up, reference end): no rule can alarm before its reference window
    closes, so the monitored healthy time of a trial starts there (missing keys count as 0).
    """
    rule = rule or {}
    warmup = float(rule.get("warmup_s", 0.0))
    ref = rule.get("reference_s") or [0.0, 0.0]
    return warmup, float(ref[0]), float(ref[1]), max(warmup, float(ref[1]))
