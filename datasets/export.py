"""Export trials as one row per sample (Parquet or CSV), and a picture of the first trial."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from .batch import TrialBatch

__all__ = ["EXPORT_COLUMNS", "METADATA_KEY", "plot_trial", "read_metadata", "to_frame", "write_table"]

EXPORT_COLUMNS = ("trial", "t_s", "u_v", "x_m", "p1_pa", "p2_pa", "x_true_m", "v_true_mps",
                  "p1_true_pa", "p2_true_pa", "xsp_true_m", "q_el1_m3ps", "q_el2_m3ps", "q_i_m3ps",
                  "label", "fault_kind", "coefficient_m3pspa", "onset_s", "seed")


def to_frame(batch: TrialBatch) -> pd.DataFrame:
    """The long table: one row per (trial, sample), columns `EXPORT_COLUMNS` in that order.

    `trial` is the trial's index within its role; `seed` the job's base seed. A batch with the
    added supply-pressure transducer (`sensors=supply_pressure`) also has `ps_pa` (Pa), after
    `p2_pa`; the recordings loader reads it back.
    """
    k, n = batch.n_trials, batch.n_samples
    tr = batch.trials
    rep = lambda col: np.repeat(tr[col].to_numpy(), n)  # noqa: E731
    data = {
        "trial": rep("index"),
        "t_s": np.tile(batch.t_s, k),
        "u_v": batch.u_v.ravel().astype(np.float64),
        "x_m": batch.x_m.ravel().astype(np.float64),
        "p1_pa": batch.p1_pa.ravel().astype(np.float64),
        "p2_pa": batch.p2_pa.ravel().astype(np.float64),
    }
    for name in EXPORT_COLUMNS[6:14]:
        data[name] = batch.truth[name].ravel()
    data["label"] = batch.label.ravel()
    data["fault_kind"] = rep("fault_kind")
    data["coefficient_m3pspa"] = rep("coefficient_m3pspa").astype(np.float64)
    data["onset_s"] = rep("onset_s").astype(np.float64)
    data["seed"] = rep("seed")
    columns = list(EXPORT_COLUMNS)
    if batch.ps_pa is not None:
        data["ps_pa"] = batch.ps_pa.ravel().astype(np.float64)
        columns.insert(columns.index("p2_pa") + 1, "ps_pa")
    return pd.DataFrame(data, columns=columns)


def _atomic(path: Path, write):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would surprise a user
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


METADATA_KEY = b"leakbench"  # the Parquet key-value metadata entry of an export's provenance


def _write_parquet(df: pd.DataFrame, tmp, metadata: dict | None) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    if metadata is not None:
        meta = dict(table.schema.metadata or {})
        meta[METADATA_KEY] = json.dumps(metadata, sort_keys=True, default=str).encode()
        table = table.replace_schema_metadata(meta)
    pq.write_table(table, tmp)


def write_table(df: pd.DataFrame, path: Path, metadata: dict | None = None) -> None:
    """Write `df` to .parquet or .csv atomically (temporary name, then rename). A Parquet file
    carries `metadata` (a JSON-able mapping, the export's provenance) under the key-value
    metadata entry `leakbench`; a CSV file has no metadata."""
    path = Path(path)
    if path.suffix == ".parquet":
        _atomic(path, lambda tmp: _write_parquet(df, tmp, metadata))
    else:
        _atomic(path, lambda tmp: df.to_csv(tmp, index=False))


def read_metadata(path) -> dict | None:
    """The `leakbench` provenance of a Parquet export (None when it has none)."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    return json.loads(meta[METADATA_KEY]) if METADATA_KEY in meta else None


def plot_trial(batch: TrialBatch, path: Path, i: int = 0) -> None:
    """Input, position, both pressures and the leak flows of trial i, one panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = batch.t_s
    row = batch.trials.iloc[i]
    fig, ax = plt.subplots(5, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(t, batch.u_v[i], lw=0.8)
    ax[0].set_ylabel("u (V)")
    ax[1].plot(t, batch.x_m[i] * 1e3, lw=0.8, label="measured")
    if batch.truth is not None:
        ax[1].plot(t, batch.truth["x_true_m"][i] * 1e3, lw=0.8, ls="--", label="true")
    ax[1].set_ylabel("x (mm)")
    ax[1].legend(loc="upper right", fontsize=7)
    for j, name in ((2, "p1"), (3, "p2")):
        ax[j].plot(t, getattr(batch, f"{name}_pa")[i] / 1e6, lw=0.5, label="measured")
        if batch.truth is not None:
            ax[j].plot(t, batch.truth[f"{name}_true_pa"][i] / 1e6, lw=0.8, label="true")
        ax[j].set_ylabel(f"{name} (MPa)")
    ax[2].legend(loc="upper right", fontsize=7)
    if batch.truth is not None:
        for name, lab in (("q_el1_m3ps", "q_el1"), ("q_el2_m3ps", "q_el2"), ("q_i_m3ps", "q_i")):
            ax[4].plot(t, batch.truth[name][i] * 6e4, lw=0.8, label=lab)
        ax[4].legend(loc="upper left", fontsize=7)
    ax[4].set_ylabel("leak (L/min)")
    ax[4].set_xlabel("t (s)")
    if np.isfinite(row["onset_s"]):
        for a in ax:
            a.axvline(row["onset_s"], color="k", lw=0.6, ls=":")
    fig.suptitle(f"trial {row['index']}: {row['fault_kind']}, k = {row['coefficient_m3pspa']:.3g} m^3/(s Pa)")
    fig.tight_layout()
    _atomic(Path(path), lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)
