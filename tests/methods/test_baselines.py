"""The reference baselines: `never` never alarms; `random` alarms at the target rate, blind."""
import numpy as np
from scipy import stats

from benchmark import metrics as M
from datasets.batch import Measurements
from methods.decision import ScoreThreshold
from methods.never import NeverDetector
from methods.random_alarm import RandomAlarmDetector

DT = 1e-2
T = np.arange(0, 40.0, DT)


def _data(k, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((4, k, T.size)).astype(np.float32)
    return Measurements(t_s=T, dt_s=DT, u_v=a[0], x_m=a[1], p1_pa=a[2], p2_pa=a[3])


def test_never_never_alarms():
    d = NeverDetector().fit(_data(2), None).run(_data(3))
    assert not d.alarm.any() and (d.isolated == -1).all() and (d.status == "ok").all()


def test_random_alarms_at_the_target_rate_in_counted_runs():
    rule = ScoreThreshold(target_fa_per_h=60.0, hold_s=0.5)  # 0.5 expected per 30 s trial
    det = RandomAlarmDetector(decision=rule).fit(_data(1), None)
    data = _data(400, seed=1)
    out = det.run(data)
    count = M.false_alarm_count(out.alarm, T, 0.5, rule.t_monitor_s, np.full(400, np.nan)).sum()
    hours = 400 * (40.0 - rule.t_monitor_s) / 3600.0
    lo, hi = stats.poisson.interval(0.999, 60.0 * hours)
    assert lo <= count <= hi
    assert set(np.unique(out.isolated[out.alarm])) <= {1, 2, 3}
    assert not out.alarm[:, T < rule.t_monitor_s].any()


def test_random_gives_a_trial_the_same_alarms_in_any_batch():
    det = RandomAlarmDetector(decision=ScoreThreshold(target_fa_per_h=300.0)).fit(_data(1), None)
    data = _data(6, seed=2)
    whole = det.run(data).alarm
    alone = det.run(Measurements(t_s=T, dt_s=DT, u_v=data.u_v[4:5], x_m=data.x_m[4:5],
                                 p1_pa=data.p1_pa[4:5], p2_pa=data.p2_pa[4:5])).alarm
    np.testing.assert_array_equal(whole[4:5], alone)
    assert whole.any()
