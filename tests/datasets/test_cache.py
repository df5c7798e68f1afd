"""The trial cache: a repeated request loads, a corrupt or partial file is regenerated."""
import numpy as np
import pandas as pd

from datasets.cache import TrialCache
from datasets.faults import Leak
from datasets.plant import load_plant
from datasets.scenario import Scenario
from datasets.simulator import simulate


def scenario():
    return Scenario(plant=load_plant("paper_stable"), duration_s=1.5,
                    leaks=(Leak("internal", 8.854e-12, onset_s=0.5),))


def same(a, b):
    for name in ("u_v", "x_m", "p1_pa", "p2_pa", "label"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    pd.testing.assert_frame_equal(a.trials, b.trials)


def test_repeated_request_loads_identical_trials(tmp_path):
    c = TrialCache(tmp_path)
    a = simulate(scenario(), 0, 2, range(3), cache=c)
    b = simulate(scenario(), 0, 2, range(3), cache=c)
    assert (c.misses, c.hits) == (1, 1)
    same(a, b)
    same(a, simulate(scenario(), 0, 2, range(3)))  # cached == freshly simulated


def test_corrupt_or_truncated_file_is_regenerated(tmp_path):
    c = TrialCache(tmp_path)
    a = simulate(scenario(), 0, 2, range(2), cache=c)
    path = c.path(scenario(), 0, 2, [0, 1])
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # a partial file
    b = simulate(scenario(), 0, 2, range(2), cache=c)
    same(a, b)
    assert c.hits == 0
    # flip bytes inside an array: the checksum catches it
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    c2 = TrialCache(tmp_path)
    same(a, simulate(scenario(), 0, 2, range(2), cache=c2))
    assert c2.hits == 0 and c2.misses == 1


def test_key_changes_with_scenario_seed_role_and_indices(tmp_path):
    c = TrialCache(tmp_path)
    s = scenario()
    paths = {c.path(s, 0, 2, [0]), c.path(s, 1, 2, [0]), c.path(s, 0, 5, [0]), c.path(s, 0, 2, [1]),
             c.path(Scenario(plant=s.plant, duration_s=1.5), 0, 2, [0])}
    assert len(paths) == 5


def test_key_changes_with_the_split_and_dev_keeps_the_key_of_before(tmp_path):
    c = TrialCache(tmp_path)
    s = scenario()
    assert c.path(s, 0, 2, [0], "test") != c.path(s, 0, 2, [0], "dev")
    assert c.path(s, 0, 2, [0], "dev") == c.path(s, 0, 2, [0])  # dev's files stay valid
    a = simulate(s, 0, 2, range(2), cache=c, split="test")
    b = simulate(s, 0, 2, range(2), cache=c, split="dev")
    assert (c.misses, c.hits) == (2, 0)  # a test chunk is never served as a dev one
    assert not np.array_equal(a.p1_pa, b.p1_pa)
    same(a, simulate(s, 0, 2, range(2), cache=c, split="test"))
    assert c.hits == 1
