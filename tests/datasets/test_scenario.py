"""`Scenario`'s own defaults against the configured scenario: code that builds a `Scenario`
without naming a field (tests, `benchmark.perf`) simulates what `python -m benchmark` does."""
import pytest

from benchmark.compose import compose_job
from datasets.scenario import Scenario

FIELDS = ("duration_s", "sample_rate_hz", "substep_s", "x0_m", "signal_kind", "signal_params",
          "noise", "variability")


@pytest.fixture(scope="module")
def configured():
    return compose_job(())[0].healthy


@pytest.mark.parametrize("field", FIELDS)
def test_dataclass_default_is_the_configured_value(configured, field):
    assert getattr(Scenario(configured.plant), field) == getattr(configured, field)
