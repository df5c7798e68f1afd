"""A cache that cannot be written (a read-only warm cache) is used as it is: what it lacks is
simulated and not stored, never a crash."""
import errno

from benchmark.compose import compose_job
from datasets import cache as cache_module
from datasets.cache import TrialCache
from datasets.simulator import simulate


def test_a_read_only_cache_simulates_what_it_lacks_without_storing_it(tmp_path, monkeypatch):
    job, _ = compose_job(["task=export", "scenario.duration_s=2", f"out={tmp_path}/x.csv"])
    cache = TrialCache(tmp_path / "cache")
    warm = simulate(job.healthy, 0, 5, range(1), cache=cache)  # stored: the cache is warm for it

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(cache_module.tempfile, "mkstemp", read_only)
    again = simulate(job.healthy, 0, 5, range(1), cache=cache)
    cold = simulate(job.healthy, 0, 5, range(1, 2), cache=cache)
    assert (again.p1_pa == warm.p1_pa).all() and cache.hits == 1
    assert cold.n_trials == 1 and len(list((tmp_path / "cache" / "trials").glob("*.npz"))) == 1
