"""An export carries its provenance in the Parquet metadata (`leakbench`, as the dataset card
says), is refused over an existing file unless overwrite=true, and creates a missing parent."""
import json

import pyarrow.parquet as pq
import pytest

from benchmark.compose import compose_job
from benchmark.tasks.export import run_export
from datasets.errors import ConfigError
from datasets.export import read_metadata
from datasets.scenario import SIMULATOR_VERSION

SHORT = ["task=export", "fault=external_1", "fault.onset_s=6", "scenario.duration_s=8", "trials=1",
         "seed=7", "progress=false"]


def test_parquet_metadata_holds_config_seed_commit_and_simulator_version(tmp_path):
    out = tmp_path / "new" / "dir" / "trials.parquet"  # a missing parent is created
    job, _ = compose_job([*SHORT, f"out={out}"])
    run_export(job)
    meta = json.loads(pq.read_schema(out).metadata[b"leakbench"])  # the card's own recipe
    assert meta == read_metadata(out)
    assert meta["seed"] == 7 and meta["role"] == 2 and meta["simulator_version"] == SIMULATOR_VERSION
    assert meta["commit"] and meta["commit"] != ""
    assert meta["config"]["fault"]["kind"] == "external_1" and meta["config"]["scenario"]["duration_s"] == 8
    assert meta["config"]["conditions"] == "default" and meta["config"]["trials"] == 1
    assert out.with_suffix(".png").is_file()


def test_an_existing_export_is_refused_unless_overwrite(tmp_path):
    out = tmp_path / "x.parquet"
    out.write_bytes(b"old")
    with pytest.raises(ConfigError, match=r"^out=.*x.parquet: exists \(add overwrite=true"):
        compose_job([*SHORT, f"out={out}"])
    out.unlink()
    out.with_suffix(".png").write_bytes(b"old picture")
    with pytest.raises(ConfigError, match=r"x.png beside it exists"):
        compose_job([*SHORT, f"out={out}"])
    out.write_bytes(b"old")
    job, _ = compose_job([*SHORT, f"out={out}", "overwrite=true"])
    run_export(job)
    assert read_metadata(out)["seed"] == 7
