"""task=structure: the toolbox's isolability of the actuator's faults with three sensors and
the load unknown, the sensor it proposes adding, and the files the task writes."""
import json

import numpy as np
import pytest

pytest.importorskip("faultdiagnosistoolbox")

from benchmark.compose import compose_job  # noqa: E402
from benchmark.provenance import MARKER  # noqa: E402
from benchmark.structure_analysis import analyse, with_sensors  # noqa: E402
from benchmark.tasks.structure import run_structure  # noqa: E402
from datasets.errors import ConfigError  # noqa: E402
from datasets.structure_model import FAULTS, build_model  # noqa: E402


@pytest.fixture(scope="module")
def result():
    return analyse()


def test_every_fault_is_detectable(result):
    assert result["detectability"]["mixed"]["not_detectable"] == []


def test_mixed_causality_isolability_is_symmetric(result):
    # the toolbox holds structural isolability to be a symmetric relation (mixed causality)
    im = np.asarray(result["isolability"]["mixed"])
    assert im.shape == (7, 7) and (np.diag(im) == 1).all()
    assert np.array_equal(im, im.T)


def test_a_chamber_bias_and_its_external_leak_are_not_isolable_with_three_sensors(result):
    assert result["non_isolable_pairs"]["mixed"] == [["external_1", "bias_p1"],
                                                     ["external_2", "bias_p2"]]


def test_one_residual_per_mso_set_isolates_as_the_model_does(result):
    assert len(result["msos"]) == 7
    assert result["mso_isolability"] == result["isolability"]["mixed"]
    for m in result["msos"]:
        assert sorted(m["faults"] + m["decoupled"]) == sorted(FAULTS)


def test_adding_the_proposed_sensors_makes_the_isolability_matrix_the_identity(result):
    model = build_model()
    for placement in result["sensor_placement"]:
        assert placement["sets"], "the toolbox proposes at least one sensor set"
        for s in placement["sets"]:
            assert s["sensors"]
            added = with_sensors(model, s["sensors"], faulty=placement["new_sensors_faulty"])
            im = np.asarray(added.IsolabilityAnalysis())
            assert np.array_equal(im, np.eye(len(im), dtype=int))
    assert [s["sensors"] for s in result["sensor_placement"][0]["sets"]] == [["F_load"]]


def test_without_the_load_cell_no_candidate_separates_the_pairs(result):
    assert all(s["non_isolable_pairs"] == result["non_isolable_pairs"]["mixed"]
               for c, s in result["single_sensor"].items() if c != "F_load")


def test_within_one_stroke_a_supply_drop_needs_the_supply_pressure_sensor(result):
    extend = next(m for m in result["modes"]
                  if m["valve"] == "extend" and m["friction"] == "slipping")
    assert ["external_1", "supply_drop"] in extend["non_isolable_pairs"]
    assert extend["placement"] == [["F_load", "ps"]]
    assert extend["with_sensors"]["F_load"] == [["external_1", "supply_drop"]]
    assert extend["with_sensors"]["ps+F_load"] == []


def test_task_writes_its_files_and_keeps_the_committed_head(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / "structure.md").write_text(f"# my commentary\n\nkept\n\n{MARKER}\nold table\n")
    job, _ = compose_job(["task=structure", f"out={out}", "progress=false"])
    run_structure(job, job_dir=tmp_path / "job")
    for name in ("structure.md", "structure.json", "isolability.png", "detectability.png"):
        assert (tmp_path / "job" / name).stat().st_size > 0, name
    data = json.loads((tmp_path / "job" / "structure.json").read_text())
    assert data["faults"] == list(FAULTS) and len(data["msos"]) == 7
    md = (tmp_path / "job" / "structure.md").read_text()
    assert "Regenerate with `python -m benchmark task=structure out=results`" in md
    assert "| `external_1` | x | . | . | x | . | . | . |" in md
    committed = (out / "structure.md").read_text()
    assert committed.startswith("# my commentary\n\nkept\n") and "old table" not in committed
    assert (out / "isolability.png").read_bytes()[:4] == b"\x89PNG"


def test_a_missing_out_directory_is_created(tmp_path):
    out = tmp_path / "new" / "results"
    job, _ = compose_job(["task=structure", f"out={out}", "progress=false"])
    run_structure(job, job_dir=tmp_path / "job")
    assert (out / "structure.md").stat().st_size > 0
    assert (out / "isolability.png").read_bytes()[:4] == b"\x89PNG"


def test_out_that_is_not_a_directory_is_a_config_error_and_writes_nothing(tmp_path):
    (tmp_path / "a_file").write_text("")
    job, _ = compose_job(["task=structure", f"out={tmp_path / 'a_file'}", "progress=false"])
    with pytest.raises(ConfigError, match="out"):
        run_structure(job, job_dir=tmp_path / "job")
    assert not (tmp_path / "job").exists()
