"""task=identify: on a simulated healthy trial whose plant was drawn with
variability=rig, the identified plant recovers the drawn bulk modulus (2%) and friction forces
(5%), and the EKF with it has lower healthy residuals than with the nominal plant."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark.compose import compose_job
from benchmark.fitted import build_detector
from datasets.plant import load_plant
from datasets.simulator import simulate

ROOT = Path(__file__).resolve().parents[2]


def friction(p, v):
    """The truth model's friction force (datasets.kernel) at velocity v > 0 (N)."""
    return p.f_slip_n + (p.f_stick_n - p.f_slip_n) * np.exp(-v / p.stribeck_mps) + p.viscous_nspm * v


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("identify")
    # identification uses no decision rule; a reference window inside the 10 s trial keeps the
    # job valid
    job, _ = compose_job(["variability=rig", "scenario.duration_s=10", "decision.reference_s=[4,8]"])
    b = simulate(job.healthy, 7, 1, range(1))
    n = b.n_samples
    pd.DataFrame({"t_s": b.t_s, **{c: getattr(b, c)[0].astype(np.float64)
                                    for c in ("u_v", "x_m", "p1_pa", "p2_pa")}}).to_csv(tmp / "rig.csv", index=False)
    out = tmp / "myrig.yaml"
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=identify", f"data={tmp / 'rig.csv'}",
                        "plant=paper_stable", "variability=rig", "scenario.duration_s=10",
                        "decision.reference_s=[4,8]", f"out={out}",
                        f"hydra.run.dir={tmp / 'run'}"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT,
                       env={**os.environ, "LEAKBENCH_CACHE": str(tmp / "c")})
    assert r.returncode == 0, r.stderr
    assert n == 10000
    return job, b, out


def test_recovers_drawn_values(identified):
    job, b, out = identified
    tr = b.trials.iloc[0]
    nominal = job.plant
    fitted = load_plant(str(out))  # a plant file usable as plant_file=PATH
    assert fitted.name == "myrig"
    assert abs(fitted.beta_pa / tr.beta_pa - 1) < 0.02
    f = tr.friction_factor
    drawn = nominal.replace(f_stick_n=nominal.f_stick_n * f, f_slip_n=nominal.f_slip_n * f,
                            viscous_nspm=nominal.viscous_nspm * f)
    assert abs(fitted.f_stick_n / drawn.f_stick_n - 1) < 0.05  # the break-away force
    # f_sl, a and d enter (with a = 6 m/s) almost only through the friction curve's slope, so
    # the check is on the friction force over the velocities the trial reaches
    v = np.abs(np.diff(b.x_m[0].astype(np.float64))) / b.dt_s
    for speed in np.linspace(0.0, np.percentile(v, 95), 5):
        assert abs(friction(fitted, speed) / friction(drawn, speed) - 1) < 0.05
    side = json.loads(out.with_suffix(".identify.json").read_text())
    assert side["rms"] < side["rms_start"] and set(side["std_errors"]) == {
        "beta_pa", "f_stick_n", "f_slip_n", "stribeck_mps", "viscous_nspm", "cd_w_m"}
    text = out.read_text()
    assert "+-" in text and "RMS residual" in text


def test_ekf_residuals_lower_with_identified_plant(identified):
    job, b, out = identified
    det = build_detector(job.method, job.decision)
    level = []
    for plant in (job.plant, load_plant(str(out))):
        det.plant_ = plant
        res = det.residuals(b.measurements())[0]
        level.append(np.mean(np.abs(res[:, 4000:, :2])))  # the paper's statistic is a mean of |e|
    assert level[1] < level[0]


def test_identify_needs_yaml_out(tmp_path):
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=identify", "out=x.txt"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("error: data=")
