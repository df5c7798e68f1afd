"""Figures in the style of the paper's Figs. 6-8: per chamber, the measured and estimated
pressure, the residual, and its moving average with the onset and the alarm level marked."""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["paper_style", "pyplot"]


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported here, not at the top: matplotlib costs a
    second of start-up that a job without figures does not pay)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def paper_style(batch, det, out_dir: Path, rule: dict, metrics_cfg: dict, max_trials: int = 1) -> list:
    """One PNG per shown trial (the first faulty and the first healthy trial)."""
    plt = pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = batch.t_s
    tr = batch.trials
    shown = []
    for kind_is_faulty in (True, False):
        idx = np.flatnonzero((tr["fault_kind"] != "none").to_numpy() == kind_is_faulty)[:max_trials]
        shown.extend(idx.tolist())
    written = []
    ref = rule.get("reference_s") or [t[0], t[0]]
    ref_mask = (t >= ref[0]) & (t < ref[1])
    for i in shown:
        row = tr.iloc[i]
        fig, ax = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
        for c, name in enumerate(("p1", "p2")):
            meas = getattr(batch, f"{name}_pa")[i] / 1e6
            ax[0, c].plot(t, meas, lw=0.4, label="measured")
            est = det.estimates.get(f"{name}_hat_pa")
            if est is not None:
                ax[0, c].plot(t, est[i] / 1e6, lw=0.6, label="estimated")
            ax[0, c].set_ylabel(f"{name} (MPa)")
            ax[0, c].legend(loc="upper right", fontsize=7)
            ax[1, c].plot(t, det.residual[i, :, c] / 1e5, lw=0.3)
            ax[1, c].set_ylabel(f"residual e_{name} (1e5 Pa)")
            stat = det.statistic[i, :, c]
            ax[2, c].plot(t, stat / 1e5, lw=0.8, label="statistic")
            if det.threshold is not None and ref_mask.any() and np.isfinite(stat[ref_mask]).any():
                level = np.nanmean(stat[ref_mask]) + det.threshold[c]
                ax[2, c].axhline(level / 1e5, color="r", lw=0.8, ls="--", label="alarm level")
            alarm_t = t[det.alarm[i]]
            if alarm_t.size:
                ax[2, c].plot(alarm_t, np.full(alarm_t.size, np.nanmin(stat) / 1e5), "|", ms=3,
                              color="r", alpha=0.3, label="raw alarm")
            ax[2, c].set_ylabel(f"statistic {name} (1e5 Pa)")
            ax[2, c].set_xlabel("t (s)")
            ax[2, c].legend(loc="upper left", fontsize=7)
            if np.isfinite(row["onset_s"]):
                for a in ax[:, c]:
                    a.axvline(row["onset_s"], color="k", lw=0.6, ls=":")
        coef = row["coefficient_m3pspa"]
        fig.suptitle(f"{det.status[i] if det.status is not None else ''} trial {row['index']}: "
                     f"{row['fault_kind']}" + (f", k = {coef:.3g} m^3/(s Pa)" if row["fault_kind"] != "none" else ""))
        fig.tight_layout()
        path = out_dir / f"trial_{row['fault_kind']}_{row['index']}.png"
        fig.savefig(path, dpi=70)
        plt.close(fig)
        written.append(path)
    return written
