"""One figure per operating condition, in the paper's style (its Figs. 4-5: position and chamber
pressures against time), with the leak flow below.

    python -m benchmark.reports.condition_figures          # writes results/conditions/*.png

Each figure is trial 0 of the evaluation role (seed 0, `variability=paper`, noise on) with an
external leak from chamber 1 at Table 2's high level from 18 s, under one condition of
`sweep=robustness` (default, load=spring|mass|force, control=position, drift=thermal), and the
two confounders with no leak. Rows: ram position x (m, measured and true); chamber pressures
p1, p2 (MPa, measured and true) with the supply pressure's drift where there is one; the true
leak flows q_el1, q_el2, q_i (L/min). The figures are made from the same trials the benchmark
evaluates, so they show what the detectors see.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from benchmark.compose import compose_job
from benchmark.figures import pyplot
from benchmark.protocol import ROLE_EVAL_FAULTY
from datasets.simulator import simulate

__all__ = ["COMMAND", "figure", "FIGURES", "LEAK", "LPM", "main", "OUT", "ROOT"]

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "conditions"
COMMAND = "python -m benchmark.reports.condition_figures"
LEAK = ["fault=external_1", "fault.level=high"]
# file stem -> overrides (the conditions of conf/sweep/robustness.yaml, then the confounders)
FIGURES = {
    "default": LEAK,
    "load_spring": LEAK + ["load=spring"],
    "load_mass": LEAK + ["load=mass"],
    "load_force": LEAK + ["load=force"],
    "control_position": LEAK + ["control=position"],
    "drift_thermal": LEAK + ["drift=thermal"],
    "confounder_sensor_bias": ["fault=none", "confounder=sensor_bias"],
    "confounder_supply_drop": ["fault=none", "confounder=supply_drop"],
}
LPM = 6e4  # (L/min) per (m^3/s)


def figure(stem: str, overrides, out_dir: Path) -> Path:
    """Simulate trial 0 under `overrides` and write `out_dir/<stem>.png`."""
    plt = pyplot()
    job, _ = compose_job(list(overrides))
    b = simulate(job.scenario, job.seed, ROLE_EVAL_FAULTY, [0], truth=True, split=job.split)
    t, tr = b.t_s, b.truth
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 6.2), sharex=True)
    ax[0].plot(t, b.x_m[0], lw=0.5, color="0.6", label="measured")
    ax[0].plot(t, tr["x_true_m"][0], lw=0.8, color="k", label="true")
    ax[0].set_ylabel("position x (m)")
    for name, col in (("p1", "C0"), ("p2", "C3")):
        ax[1].plot(t, getattr(b, f"{name}_pa")[0] / 1e6, lw=0.3, color=col, alpha=0.35)
        ax[1].plot(t, tr[f"{name}_true_pa"][0] / 1e6, lw=0.8, color=col, label=f"{name} (true; measured pale)")
    ax[1].set_ylabel("pressure (MPa)")
    for name, lab in (("q_el1_m3ps", "external, chamber 1"), ("q_el2_m3ps", "external, chamber 2"),
                      ("q_i_m3ps", "internal (1 to 2)")):
        ax[2].plot(t, tr[name][0] * LPM, lw=0.8, label=lab)
    ax[2].set_ylabel("leak flow (L/min)")
    ax[2].set_xlabel("t (s)")
    row = b.trials.iloc[0]
    onset = row["onset_s"]
    if np.isfinite(onset):
        for a in ax:
            a.axvline(onset, color="k", lw=0.6, ls=":")
    for a in ax:
        a.legend(loc="upper left", fontsize=7, ncol=3)
    kind = row["fault_kind"]
    what = (f"{kind}, k = {row['coefficient_m3pspa']:.3g} m^3/(s Pa)" if kind in ("external_1", "external_2", "internal")
            else f"{kind} (no leak)")
    fig.suptitle(f"{job.scenario.conditions.label}: {what}, onset {onset:g} s", fontsize=10)
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{stem}.png"
    fig.savefig(path, dpi=55)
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
