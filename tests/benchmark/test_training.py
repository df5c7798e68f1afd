"""benchmark.training: the labelled training/validation trials of a supervised method.

Short trials (14 s, reference window [2, 5) s, onsets 6-9 s) and a handful of trials each.
"""
import numpy as np
import pytest

from benchmark.compose import compose_job
from benchmark.protocol import ROLE_TRAINING, ROLE_VALIDATION
from benchmark import training as T
from datasets.cache import TrialCache
from datasets.errors import ConfigError
from datasets.faults import CODES, KINDS

N_TRAIN, N_VAL = 8, 4


def short(tmp, *extra):
    return ["method=mlp", "scenario.duration_s=14", "decision.reference_s=[2.0,5.0]",
            "decision.warmup_s=2.0", "fault=internal", "fault.onset_s=8.0", "trials=2",
            "calibration_trials=4", f"method.training.trials={N_TRAIN}",
            f"method.training.validation_trials={N_VAL}",
            "method.training.onset_range_s=[6.0,9.0]", "method.training.coefficient_range=[0.5,2.0]",
            "progress=false", f"cache_dir={tmp}", *extra]


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="module")
def specs(cache_dir):
    job, _ = compose_job(short(cache_dir))
    return job, T.training_specs(job, TrialCache(cache_dir))


def test_sizes_roles_and_balanced_kinds(specs):
    job, (tr, va) = specs
    assert (tr.n_trials, va.n_trials) == (N_TRAIN, N_VAL)
    assert tr.n_samples == job.healthy.n_samples
    assert (tr.trials["role"] == ROLE_TRAINING).all() and (va.trials["role"] == ROLE_VALIDATION).all()
    assert tr.trials["index"].tolist() == list(range(N_TRAIN))
    assert (tr.trials["seed"] == job.seed).all()
    assert tr.trials["fault_kind"].tolist() == [KINDS[i % 4] for i in range(N_TRAIN)]
    assert va.trials["fault_kind"].tolist() == [KINDS[i % 4] for i in range(N_VAL)]


def test_coefficients_and_onsets_in_their_ranges(specs):
    job, (tr, va) = specs
    low = T.table2_low_levels()
    for b in (tr, va):
        for i, row in b.trials.iterrows():
            if row["fault_kind"] == "none":
                assert row["coefficient_m3pspa"] == 0.0 and np.isnan(row["onset_s"])
                assert (b.label[i] == 0).all()
                continue
            factor = row["coefficient_m3pspa"] / low[row["fault_kind"]]
            assert 0.5 <= factor <= 2.0
            assert 6.0 <= row["onset_s"] <= 9.0
            # labels: healthy before the onset, the kind's code from it on
            after = b.t_s >= row["onset_s"]
            assert (b.label[i, ~after] == 0).all() and (b.label[i, after] == CODES[row["fault_kind"]]).all()
    # drawn, not constant
    faulty = tr.trials[tr.trials.fault_kind != "none"]
    assert faulty["onset_s"].nunique() == len(faulty)


def test_levels_come_from_the_fault_configs():
    from omegaconf import OmegaConf

    for kind, level in T.table2_low_levels().items():
        cfg = OmegaConf.load(T.CONF_DIR / "fault" / f"{kind}.yaml")
        assert level == float(cfg.levels.low)


def test_a_trial_draw_depends_only_on_its_own_seed():
    a = T.trial_draw(0, ROLE_TRAINING, 5, "external_1", (0.3, 3.0), (12.0, 30.0))
    assert a == T.trial_draw(0, ROLE_TRAINING, 5, "external_1", (0.3, 3.0), (12.0, 30.0))
    assert a != T.trial_draw(0, ROLE_VALIDATION, 5, "external_1", (0.3, 3.0), (12.0, 30.0))
    assert a != T.trial_draw(1, ROLE_TRAINING, 5, "external_1", (0.3, 3.0), (12.0, 30.0))
    # log-uniform over the range: the factors' logs spread over [log 0.3, log 3]
    f = np.array([T.trial_draw(0, ROLE_TRAINING, i, "internal", (0.3, 3.0), (12.0, 30.0))[0]
                  for i in range(400)]) / T.table2_low_levels()["internal"]
    assert f.min() >= 0.3 and f.max() <= 3.0
    assert abs(np.median(np.log(f))) < 0.15  # the log-midpoint of [0.3, 3] is log(0.95)


def test_a_trial_draw_in_dev_is_the_draw_of_before_and_test_draws_afresh():
    args = (0, ROLE_TRAINING, 5, "internal", (0.3, 3.0), (12.0, 30.0))
    before = (6.016352976104347e-12, 16.941868767949277)  # captured before splits existed
    assert T.trial_draw(*args) == before and T.trial_draw(*args, split="dev") == before
    assert T.trial_draw(*args, split="test") != before


def test_prefix_property_more_trials_keep_the_first(cache_dir, specs):
    """Trial i is the same whatever the number of trials (its draw is its own)."""
    job, (tr, _) = specs
    job2, _ = compose_job(short(cache_dir, "method.training.trials=4",
                                "method.training.validation_trials=4"))
    tr2, _ = T.training_specs(job2, TrialCache(cache_dir))
    np.testing.assert_array_equal(tr2.p1_pa, tr.p1_pa[:4])
    np.testing.assert_array_equal(tr2.trials["onset_s"], tr.trials["onset_s"][:4])


def test_independent_of_the_evaluated_fault(cache_dir, specs):
    _, (tr, va) = specs
    job2, _ = compose_job(short(cache_dir, "fault=external_2", "fault.coefficient=9e-12"))
    tr2, va2 = T.training_specs(job2, TrialCache(cache_dir))
    np.testing.assert_array_equal(tr2.x_m, tr.x_m)
    np.testing.assert_array_equal(va2.p2_pa, va.p2_pa)


@pytest.mark.parametrize("override,key", [
    ("method.training.onset_range_s=[6.0,15.0]", "method.training.onset_range_s"),
    ("method.training.onset_range_s=[4.0,9.0]", "method.training.onset_range_s"),  # before ref end
    ("method.training.onset_range_s=[9.0,6.0]", "method.training.onset_range_s"),
    ("method.training.coefficient_range=[0.0,2.0]", "method.training.coefficient_range"),
    ("method.training.trials=3", "method.training.trials"),
    ("+method.training.bogus=1", "method.training.bogus"),
])
def test_bad_training_keys_are_config_errors(cache_dir, override, key):
    """The one validator refuses them when the job is composed, naming the key."""
    with pytest.raises(ConfigError) as e:
        compose_job(short(cache_dir, override))
    assert e.value.key == key
