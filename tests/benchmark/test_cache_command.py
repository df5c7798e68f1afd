"""`python -m benchmark.cache info|clear`: location, size and files; clear asks for --yes and
removes only the cache's own directories."""
from benchmark.cache import main


def _cache(tmp_path):
    root = tmp_path / "cache"
    (root / "trials").mkdir(parents=True)
    (root / "detectors").mkdir()
    (root / "trials" / "a.npz").write_bytes(b"x" * 1500)
    (root / "trials" / "b.npz").write_bytes(b"x" * 500)
    (root / "detectors" / "d.npz").write_bytes(b"x" * 100)
    (root / "notes.txt").write_text("not the cache's")
    return root


def test_info_gives_location_size_and_files(tmp_path, capsys):
    root = _cache(tmp_path)
    assert main(["info", "--dir", str(root)]) == 0
    out = capsys.readouterr().out
    assert f"cache: {root}" in out
    lines = [line.split() for line in out.splitlines()[1:]]
    assert lines == [["total", "2.1", "kB", "3", "files"], ["trials/", "2.0", "kB", "2", "files"],
                     ["detectors/", "100", "B", "1", "files"]]


def test_info_uses_leakbench_cache(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("LEAKBENCH_CACHE", str(tmp_path / "none"))
    assert main(["info"]) == 0
    assert f"cache: {tmp_path / 'none'} (does not exist yet)" in capsys.readouterr().out


def test_clear_needs_yes_and_keeps_other_files(tmp_path, capsys):
    root = _cache(tmp_path)
    assert main(["clear", "--dir", str(root)]) == 2
    assert "add --yes" in capsys.readouterr().err and (root / "trials" / "a.npz").exists()
    assert main(["clear", "--dir", str(root), "--yes"]) == 0
    assert "removed 3 files (2.1 kB)" in capsys.readouterr().out
    assert sorted(p.name for p in root.iterdir()) == ["notes.txt"]
