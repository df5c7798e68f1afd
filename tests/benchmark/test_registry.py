"""The registry (benchmark/registry.py): methods and rules from their YAML tags alone, the
valid (method, rule) pairs, the sweep resolvers, and its errors."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from benchmark import registry
from benchmark.compose import compose_config

ROOT = Path(__file__).resolve().parents[2]


def test_listing_imports_no_method_and_no_torch():
    code = ("import json, sys\n"
            "from benchmark import registry\n"
            "registry.methods(include_plugins=True); registry.rules(); registry.valid_pairs()\n"
            "print(json.dumps(sorted(m for m in sys.modules if m == 'torch' or m.startswith(('torch.', 'methods')))))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout) == []


def test_every_method_yaml_is_registered_with_its_tags():
    entries = registry.methods()
    assert sorted(entries) == sorted(p.stem for p in (ROOT / "conf" / "method").glob("*.yaml"))
    for name, e in entries.items():
        assert e.kind in registry.KINDS and e.channels and e.plugin is None, name
        assert e.path == ROOT / "conf" / "method" / f"{name}.yaml"


def test_pairs_follow_needs_and_context():
    rules, default = registry.rules(), registry.default_rule()
    pairs = registry.valid_pairs()
    for name, e in registry.methods().items():
        got = [r for m, r in pairs if m == name]
        if e.kind == "scorer":
            assert got == [default], name  # no rule of its own choice: the default group's windows
        else:
            assert got == [r for r in [default, *[x for x in rules if x != default]]
                           if set(rules[r].needs) <= set(e.context)], name
    assert ("arx", "chi2") not in pairs and ("ekf", "chi2") in pairs  # chi2 needs nis
    assert registry.valid_pairs(["cusum"], where={"estimates_leak": True}) == []


def test_cases_zip_blocks_and_refuse_ragged_ones():
    cols = registry.cases(False, {"rules": ["cusum", "chi2"], "variability": "rig"},
                          {"methods": {"estimates_leak": True}, "variability": "paper"})
    methods, rules = cols["method"].split(","), cols["decision"].split(",")
    assert len(methods) == len(rules) == len(cols["variability"].split(","))
    assert ("ekf", "chi2") in zip(methods, rules) and ("arx", "chi2") not in zip(methods, rules)
    leak_methods = [n for n, e in registry.methods().items() if e.estimates_leak]
    assert cols["variability"].split(",")[-1] == "paper"
    assert methods[-len(leak_methods):] == leak_methods and "ekf_aug" in leak_methods
    with pytest.raises(registry.RegistryError, match="same keys"):
        registry.cases(False, {"variability": "rig"}, {"fault.law": "orifice"})
    with pytest.raises(registry.RegistryError, match="rule nope: unknown"):
        registry.cases(False, {"rules": ["nope"]})


def test_the_resolvers_give_the_sweeps_their_methods():
    cfg = compose_config(["sweep=ci"])
    assert cfg.hydra.sweeper.params.method == ",".join(registry.methods())
    rules = compose_config(["sweep=rules"]).hydra.sweeper.list_params  # a resolver's dict
    assert list(zip(rules["method"].split(","), rules["decision"].split(","))) == \
        registry.valid_pairs(["cusum", "glr", "chi2"])


@pytest.fixture
def conf_copy(tmp_path, monkeypatch):
    """A copy of conf/ the registry reads instead (caches dropped before and after)."""
    conf = tmp_path / "conf"
    shutil.copytree(ROOT / "conf", conf)
    monkeypatch.setattr(registry, "CONF_DIR", conf)
    registry.refresh()
    yield conf
    monkeypatch.undo()
    registry.refresh()


def test_a_method_without_tags_is_an_error_naming_its_file(conf_copy):
    (conf_copy / "method" / "bare.yaml").write_text("_target_: x.Y\nname: bare\n")
    with pytest.raises(registry.RegistryError, match=r"bare\.yaml: tags: missing"):
        registry.methods()


@pytest.mark.parametrize("tags,why", [("{kind: filter, channels: [e1]}", "tags.kind=filter"),
                                      ("{kind: residual}", "tags.channels: missing"),
                                      ("{kind: residual, channels: [e1], streams: yes-ish}", "tags.streams"),
                                      ("{kind: residual, channels: [e1], colour: red}", "tags.colour: unknown")])
def test_bad_tags_are_errors_naming_the_tag(conf_copy, tags, why):
    (conf_copy / "method" / "bad.yaml").write_text(f"_target_: x.Y\ntags: {tags}\n")
    with pytest.raises(registry.RegistryError, match=why):
        registry.methods()


def test_a_new_method_yaml_joins_the_pairs_without_any_other_edit(conf_copy):
    (conf_copy / "method" / "new_one.yaml").write_text(
        "_target_: x.Y\ntags: {kind: residual, channels: [e1, e2], context: [dp_sign, nis]}\n")
    assert [r for m, r in registry.valid_pairs() if m == "new_one"] == ["ma", "chi2", "cusum", "glr"]
