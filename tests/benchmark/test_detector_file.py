"""A detector file is data: task=monitor rebuilds the detector from the registry's method and
rule with the file's plain values, and refuses anything else before building anything; values
that reach a generated job directory name cannot move it out of outputs/ or multirun/."""
import json
from pathlib import Path

import numpy as np
import pytest
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf, open_dict

from benchmark import registry
from benchmark.compose import compose_config, compose_job
from benchmark.detector_config import load_detector_file, read_detector_file
from benchmark.dirnames import safe_dirname
from datasets.errors import ConfigError


def _pair(tmp_path, meta, name="detector"):
    npz = tmp_path / f"{name}.npz"
    np.savez(npz, a=np.zeros(2))
    npz.with_suffix(".json").write_text(json.dumps(meta))
    return npz


def _ekf_meta():
    job, _ = compose_job(["method=ekf"])
    return {"method": job.method, "decision": job.decision, "plant": job.plant.to_dict(),
            "sample_rate_hz": 1000.0}


def test_a_nested_target_is_refused_and_nothing_is_written(tmp_path):
    meta = _ekf_meta()
    dst = tmp_path / "copied"
    meta["method"]["q_diag"] = {"_target_": "shutil.copyfile", "src": __file__, "dst": str(dst)}
    npz = _pair(tmp_path, meta)
    with pytest.raises(ConfigError, match=r"detector.json: method.q_diag._target_: a detector file holds data only"):
        load_detector_file(npz)
    assert not dst.exists()


def test_a_target_that_is_not_the_registered_one_is_refused(tmp_path):
    meta = _ekf_meta()
    meta["method"]["_target_"] = "os.system"
    with pytest.raises(ConfigError, match="not a registered method"):
        read_detector_file(_pair(tmp_path, meta))


def test_the_detector_is_built_from_the_registrys_target_with_plain_values(tmp_path):
    meta = read_detector_file(_pair(tmp_path, _ekf_meta()))
    assert meta["method_name"] == "ekf" and meta["rule"] == "ma"
    assert meta["method"]["_target_"] == registry.methods()["ekf"].target
    assert meta["decision"]["_target_"] == registry.rules()["ma"].target


def test_a_file_naming_its_method_and_rule_must_match_their_targets(tmp_path):
    meta = {**_ekf_meta(), "method_name": "arx"}  # ekf's parameters under arx's name
    with pytest.raises(ConfigError, match="is not method arx's"):
        read_detector_file(_pair(tmp_path, meta))


def test_an_unusable_rule_in_a_file_is_refused(tmp_path):
    job, _ = compose_job(["method=arx"])
    chi2, _ = compose_job(["method=ekf", "decision=chi2"])
    meta = {"method": job.method, "decision": chi2.decision}
    with pytest.raises(ConfigError, match="decision.*needs nis"):
        read_detector_file(_pair(tmp_path, meta))


@pytest.mark.parametrize("entry, value", [("decision.threshold_", np.nan),
                                          ("decision.per_channel_threshold_", [1.0, np.inf])])
def test_a_non_finite_fitted_threshold_is_refused_naming_the_file_and_the_entry(tmp_path, entry, value):
    npz = _pair(tmp_path, _ekf_meta())
    np.savez(npz, **{"decision.threshold_": 2.0, "decision.dt_s_": 0.001, entry: np.array(value)})
    with pytest.raises(ConfigError) as e:
        load_detector_file(npz)
    assert e.value.key == "detector" and e.value.value == str(npz)
    assert f"detector.npz: {entry}:" in e.value.why and "is not finite" in e.value.why
    assert "np." not in str(e.value) and len(str(e.value).splitlines()) == 1


def _run_dir(overrides) -> Path:
    cfg = compose_config(overrides)
    HydraConfig.instance().set_config(cfg)
    return Path(str(cfg.hydra.run.dir))


def test_a_value_with_dot_dot_cannot_move_the_job_dir_out_of_outputs(tmp_path):
    d = _run_dir(["method.name=x/../../.."])
    resolved = (tmp_path / d).resolve()
    assert resolved.is_relative_to((tmp_path / "outputs").resolve()), d
    assert d.parts[0] == "outputs" and len(d.parts) == 3 and ".." not in d.parts


def test_a_sweep_subdir_stays_in_the_sweep_dir():
    cfg = compose_config(["method.name=a/../../../b"])
    with open_dict(cfg):
        cfg.hydra.job.num = 0
    HydraConfig.instance().set_config(cfg)
    sub = Path(str(OmegaConf.select(cfg, "hydra.sweep.subdir")))
    assert len(sub.parts) == 1 and sub.name.startswith("0_")


def test_an_explicit_run_dir_is_the_users_choice(tmp_path):
    d = _run_dir([f"hydra.run.dir={tmp_path}/runs/../mine"])
    assert str(d) == f"{tmp_path}/runs/../mine"


@pytest.mark.parametrize("text,expected", [("a=1,b=2", "a=1,b=2"), ("x/../..", "x_.._.."),
                                           ("a\\b\x00c\nd", "a_b_c_d"),
                                           ("++fault.level=high,fault=internal", "fault.level=high,fault=internal")])
def test_safe_dirname_makes_one_path_component(text, expected):
    assert safe_dirname(text) == expected


def test_safe_dirname_cuts_long_names_with_a_hash():
    a, b = safe_dirname("k=" + "v" * 400), safe_dirname("k=" + "v" * 399 + "w")
    assert len(a.encode()) <= 240 and a != b
