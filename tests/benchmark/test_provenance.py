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


def test_an_updated_stamp_keeps_the_pages_regenerating_command_and_names_the_update(tmp_path):
    from benchmark.provenance import MARKER, previous_command, updated_stamp

    page = tmp_path / "t.md"
    assert previous_command(page) is None
    assert updated_stamp(page, "upd").startswith("Regenerate with `upd`. Updated at this "
                                                 "commit by `upd`")
    page.write_text(f"# head naming `x`\n{MARKER}\nRegenerate with `python -m r --all`.\n\nmore")
    assert previous_command(page) == "python -m r --all"
    s = updated_stamp(page, "python -m r --methods m --update")
    assert s.startswith("Regenerate with `python -m r --all`. Updated at this commit by "
                        "`python -m r --methods m --update`")
    assert "commit" in s.split("\n\n", 1)[1]
