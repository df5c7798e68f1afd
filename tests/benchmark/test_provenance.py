"""Provenance of committed tables (benchmark/provenance.py)."""
from benchmark.provenance import MARKER, stamp, write_below_head


def test_regenerating_keeps_the_hand_written_head(tmp_path):
    p = tmp_path / "t.md"
    write_below_head(p, "table 1\n", "# Title\n\n")
    assert p.read_text() == f"# Title\n\n{MARKER}\ntable 1\n"
    p.write_text(p.read_text().replace("# Title\n\n", "# Title\n\nReading it: commentary.\n\n"))
    write_below_head(p, "table 2\n", "# Title\n\n")
    assert p.read_text() == f"# Title\n\nReading it: commentary.\n\n{MARKER}\ntable 2\n"


def test_stamp_names_the_command_and_the_commit():
    s = stamp("python -m benchmark.reports.table2")
    assert "`python -m benchmark.reports.table2`" in s and "commit " in s and "numpy" in s
    assert "Benchmark version " in s
