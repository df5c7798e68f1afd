"""Every input signal's default keeps a healthy default trial inside the ram's stroke (the ram
integrates its input: a low-frequency component would drive it into an end stop)."""
import numpy as np
import pytest

from benchmark.compose import CONF_DIR, compose_job
from benchmark.protocol import ROLE_EVAL_HEALTHY
from datasets.simulator import simulate

SIGNALS = sorted(p.stem for p in (CONF_DIR / "signal").glob("*.yaml"))


@pytest.mark.parametrize("signal", SIGNALS)
def test_a_healthy_default_trial_stays_inside_the_stroke(signal):
    job, _ = compose_job([f"signal={signal}"])
    batch = simulate(job.healthy, 0, ROLE_EVAL_HEALTHY, range(8))
    assert np.isnan(batch.trials["end_stop_s"].to_numpy(float)).all(), batch.trials["end_stop_s"].tolist()
    stroke = job.plant.x_max_m - job.plant.x_min_m
    assert batch.x_m.min() > job.plant.x_min_m + 0.02 * stroke
    assert batch.x_m.max() < job.plant.x_max_m - 0.02 * stroke


def test_the_signal_list_is_the_four_of_the_config():
    assert SIGNALS == ["chirp", "random", "sine", "steps"]
