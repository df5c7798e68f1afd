"""The README's export command, exactly as given, writes the long table and a PNG."""
import subprocess
import sys

import numpy as np
import pandas as pd

from datasets.export import EXPORT_COLUMNS


def test_export_command_writes_columns_and_png(tmp_path):
    out = tmp_path / "FILE.parquet"
    cmd = [sys.executable, "-m", "benchmark", "task=export", "fault=external_1", "fault.level=high",
           "noise=none", "trials=2", "seed=0", f"out={out}"]
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300,
                       env={**__import__("os").environ, "LEAKBENCH_CACHE": str(tmp_path / "c")})
    assert r.returncode == 0, r.stderr
    df = pd.read_parquet(out)
    assert tuple(df.columns) == EXPORT_COLUMNS
    assert len(df) == 2 * 40000
    assert set(df["trial"]) == {0, 1}
    assert (df["fault_kind"] == "external_1").all()
    np.testing.assert_allclose(df["coefficient_m3pspa"], 3.334e-12)
    before = df[df.t_s < 18.0]
    assert (before[["q_el1_m3ps", "q_el2_m3ps", "q_i_m3ps"]] == 0).all().all()
    assert (before["label"] == 0).all() and (df[df.t_s >= 18.0]["label"] == 1).all()
    # noise=none: measured equals true (position up to float32 storage)
    np.testing.assert_allclose(df["p1_pa"], df["p1_true_pa"], rtol=1e-6)
    assert out.with_suffix(".png").stat().st_size > 10_000
