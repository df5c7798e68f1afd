"""One figure per operating condition, in the paper's style (its Figs. 4-5: position and chamber
pressures against time), with the leak flow below.

    python -m benchmark.reports.condition_figures          # writes results/conditions/*.png

Each figure is trial 0 of the evaluation role (seed 0, `variability=paper`, noise on) with an
external leak from chamber 1 at Table 2's high level from 18 s, under one condition of
`sweep=robustness` (default, load=spring|mass|force, control=position, drift=thermal), and the
two non-leak faults (bias_p1, supply_drop at their conf/fault sizes) with no leak. Rows: ram position x (m, measured and true); chamber pressures
p1, p2 (MPa, measured and true); the true leak flows q_el1, q_el2, q_i (L/min). The title names
the condition and the fault with its size (the trial's mean leak flow in L/min); the onset is
labelled. The figures are made from the same trials the benchmark evaluates, so they show what
the detectors see.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from benchmark.compose import compose_job
from benchmark.figures import pyplot, save_small_png
from benchmark.protocol import ROLE_EVAL_FAULTY
from datasets.simulator import simulate

__all__ = ["COMMAND", "figure", "FIGURES", "LEAK", "LPM", "main", "OUT", "ROOT"]

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "conditions"
COMMAND = "python -m benchmark.reports.condition_figures"
LEAK = ["fault=external_1", "fault.level=high"]
# file stem -> overrides (the conditions of conf/sweep/robustness.yaml, then non-leak faults)
FIGURES = {
    "default": LEAK,
    "load_spring": LEAK + ["load=spring"],
    "load_mass": LEAK + ["load=mass"],
    "load_force": LEAK + ["load=force"],
    "control_position": LEAK + ["control=position"],
    "drift_thermal": LEAK + ["drift=thermal"],
    "bias_p1": ["fault=bias_p1"],
    "supply_drop": ["fault=supply_drop"],
}
LPM = 6e4  # (L/min) per (m^3/s)


def _what(row) -> str:
    """The fault of a figure's trial: the leak or the non-leak fault, with its size."""
    kind = row["fault_kind"]
    if kind in ("external_1", "external_2", "internal"):
        return (f"{kind} leak of {row['mean_leak_lpm']:.3g} L/min "
                f"(k = {row['coefficient_m3pspa']:.3g} m³/(s·Pa)) from {row['onset_s']:g} s")
    if kind in ("bias_p1", "bias_p2"):
        return (f"sensor bias of {row['fault_size'] / 1e3:g} kPa on p{kind[-1]} "
                f"from {row['onset_s']:g} s, no leak")
    if kind == "bias_x":
        return f"position sensor bias of {row['fault_size'] * 1e3:g} mm from {row['onset_s']:g} s, no leak"
    if kind == "supply_drop":
        return f"supply pressure drop of {row['fault_size']:.0%} from {row['onset_s']:g} s, no leak"
    return f"{kind}, no leak"


def figure(stem: str, overrides, out_dir: Path) -> Path:
    """Simulate trial 0 under `overrides` and write `out_dir/<stem>.png`."""
    plt = pyplot()
    job, _ = compose_job(list(overrides))
    b = simulate(job.scenario, job.seed, ROLE_EVAL_FAULTY, [0], truth=True, split=job.split)
    t, tr = b.t_s, b.truth
    row = b.trials.iloc[0]
    sl = slice(None, None, max(1, t.size // 8000))  # every 5th sample at 1 kHz: a small PNG
    fig = plt.figure(figsize=(10.0, 7.4))
    grid = fig.add_gridspec(3, 1, left=0.085, right=0.985, bottom=0.07, top=0.88, hspace=0.42)
    ax = [fig.add_subplot(grid[0])]
    ax += [fig.add_subplot(grid[j], sharex=ax[0]) for j in (1, 2)]
    # the true signal a broad pale band, the measurement a thin line on it: both stay visible
    ax[0].plot(t[sl], tr["x_true_m"][0][sl], lw=2.6, color="C2", alpha=0.45, label="true")
    ax[0].plot(t[sl], b.x_m[0][sl], lw=0.5, color="0.1", label="measured")
    ax[0].set_ylabel("position x (m)")
    for name, col in (("p1", "C0"), ("p2", "C3")):
        ax[1].plot(t[sl], tr[f"{name}_true_pa"][0][sl] / 1e6, lw=2.6, color=col, alpha=0.4,
                   label=f"{name} true")
        ax[1].plot(t[sl], getattr(b, f"{name}_pa")[0][sl] / 1e6, lw=0.35, color=col,
                   label=f"{name} measured")
    ax[1].set_ylabel("pressure (MPa)")
    for name, lab in (("q_el1_m3ps", "external, chamber 1"), ("q_el2_m3ps", "external, chamber 2"),
                      ("q_i_m3ps", "internal (chamber 1 to 2)")):
        ax[2].plot(t, tr[name][0] * LPM, lw=0.9, label=lab)
    ax[2].set_ylabel("true leak flow (L/min)")
    ax[2].set_xlabel("t (s)")
    onset = row["onset_s"]
    if np.isfinite(onset):
        label = "leak onset" if row["fault_kind"] in ("external_1", "external_2", "internal") \
            else f"{row['fault_kind']} onset"
        for a in ax:
            a.axvline(onset, color="k", lw=0.9, ls=":")
        ax[0].annotate(f"{label} {onset:g} s", xy=(onset, 1.0), xycoords=("data", "axes fraction"),
                       xytext=(3, -3), textcoords="offset points", ha="left", va="top")
    for a in ax:
        a.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=4, frameon=False,
                 borderaxespad=0.1)
    for a in ax[:2]:
        a.tick_params(labelbottom=False)
    ax[0].set_xlim(t[0], t[-1])
    fig.suptitle(f"{job.scenario.conditions.label}: "
                 f"{_what(row)}", y=0.985, va="top")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{stem}.png"
    save_small_png(fig, path)
    plt.close(fig)
    return path


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default=str(OUT))
    a = ap.parse_args(argv)
    out = Path(a.out_dir)
    for stem, ovs in FIGURES.items():
        p = figure(stem, ovs, out)
        print(f"wrote {p} ({p.stat().st_size // 1024} KiB)", file=sys.stderr)
    (out / "README.md").write_text(
        f"# Operating conditions, one trial each\n\nRegenerate: `{COMMAND}` "
        "(benchmark/reports/condition_figures.py says what each figure shows).\n")


if __name__ == "__main__":
    main()
