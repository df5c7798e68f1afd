"""The README against the repository: its methods table names registered methods and files that
exist (a new method needs no README row to pass), and the commands it documents name modules
that exist."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

from benchmark import registry

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()


def methods_table() -> list[tuple[str, list[str]]]:
    """(method, [files]) of each row of the README's `## Methods` table."""
    section = README.split("## Methods", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`"):
            rows.append((cells[0].strip("`"), re.findall(r"`([^`]+)`", cells[2])))
    return rows


def test_methods_table_rows_name_registered_methods_and_existing_files():
    rows = methods_table()
    assert rows, "no methods table under ## Methods"
    known = registry.methods()
    for name, files in rows:
        assert name in known, f"README row {name}: not a registered method"
        assert files, f"README row {name}: no file"
        for f in files:
            assert (ROOT / f).exists(), f"README row {name}: no file {f}"


def test_documented_python_m_commands_name_existing_modules():
    mods = set(re.findall(r"python -m\s+(benchmark(?:\.[a-z_0-9]+)*)", README))
    assert "benchmark.reports.curve" in mods and "benchmark.perf" in mods
    for mod in sorted(mods):
        assert importlib.util.find_spec(mod) is not None, f"README: python -m {mod}: no such module"


def python_api_example() -> str:
    """The code block of the README's `## Python API` section."""
    section = README.split("## Python API", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1, "## Python API holds one python block"
    return blocks[0]


def test_python_api_example_runs_and_its_stream_matches_its_batch_run(tmp_path, monkeypatch,
                                                                      capsys):
    """The README's Python API example, run as it stands (in a scratch directory, with its own
    cache): simulate, fit, run, score, save/load `detector.npz`, stream."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("LEAKBENCH_CACHE", str(tmp_path / "cache"))
    code = python_api_example()
    for name in ("simulate(", ".fit(", ".run(", "metrics.", "load_fitted(", "start("):
        assert name in code, f"the example no longer shows {name}"
    scope: dict = {"__name__": "readme_example"}
    exec(compile(code, "README.md#python-api", "exec"), scope)  # noqa: S102
    out = capsys.readouterr().out
    assert "detected within 5 s: 100%" in out and "internal" in out
    assert (tmp_path / "detector.npz").is_file() and (tmp_path / "detector.json").is_file()
    assert len(scope["alarms"]) == scope["leaking"].n_samples and any(scope["alarms"])
