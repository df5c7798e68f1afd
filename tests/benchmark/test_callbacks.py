"""Hydra callbacks (benchmark/callbacks.py): a sweep's own tables at the end of a multirun."""
from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from benchmark.callbacks import SweepTablesCallback

CALLS = []


def record(sweep_dir):
    CALLS.append(sweep_dir)


def broken(sweep_dir):
    raise RuntimeError("no trials")


def _cfg(tmp_path):
    return OmegaConf.create({"hydra": {"sweep": {"dir": str(tmp_path)}}})


def test_tables_writer_gets_the_sweep_dir(tmp_path):
    CALLS.clear()
    SweepTablesCallback(writer=f"{__name__}.record").on_multirun_end(_cfg(tmp_path))
    assert [str(c) for c in CALLS] == [str(tmp_path)]


def test_a_failing_tables_writer_fails_the_run(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        SweepTablesCallback(writer=f"{__name__}.broken").on_multirun_end(_cfg(tmp_path))
    assert e.value.code == 1
    assert "broken" in capsys.readouterr().err
