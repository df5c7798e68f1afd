"""task=identify: a plant's uncertain parameters from a healthy recording.

`python -m benchmark task=identify data=PATH plant=NAME (or plant_file=PATH) out=PLANT.yaml`

Estimates the bulk modulus beta, the friction parameters f_st, f_sl, a, d and the valve gain
Cd*w by nonlinear least squares (`scipy.optimize.least_squares`, trust region reflective, in
log-parameters so each stays positive) on the project's truth model: the simulator's kernel
(`datasets.kernel.simulate_batch` with `datasets.simulator.pack_params`) driven by the recorded
input. The residual form is a **short-horizon prediction error** (multiple shooting with fixed
starts): each recording is cut into segments of `horizon_s` (0.2 s); each segment is simulated
open loop from the state measured at its start (pressures and position as measured, velocity by
a central difference of the position over +-`v_half` samples, spool at k_sp*u at rest) and its
simulated pressures and position are compared with the measured ones, each divided by its
sensor noise (pressure sigma, encoder step / sqrt(12)), skipping the first `skip_s` of each
segment (the start-up of the spool and of a start-velocity error). A full-length open-loop run
is not used: the ram is an integrator, so the open-loop position drifts and the pressures with
it over a 40 s trial, and the cost would then measure that drift, not the parameters.

Standard errors come from the Jacobian at the optimum, sigma^2 (J^T J)^-1 with sigma^2 the
residual variance (and are on the parameters, from those of the log-parameters). The written
YAML is a complete plant file (`plant_file=PLANT.yaml`); the estimates, their standard errors,
the start values and the fit's RMS residual (in sensor-noise units, and per signal in SI) are
in its header comments and in `PLANT.identify.json` beside it.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from benchmark.io_checks import make_parent
from benchmark.progress import bar
from benchmark.tasks.recorded import load_job_recordings
from datasets import kernel as K
from datasets.errors import ConfigError
from datasets.plant import PlantParams
from datasets.simulator import pack_params

__all__ = ["DEFAULT_PARAMS", "Identification", "identify", "PARAMS", "plant_yaml", "run_identify"]

# name in the result -> (PlantParams field, kernel index); Cd*w is a product that the kernel
# sees as P_KV = Cd*w*sqrt(2/rho): the fit scales w_m and keeps cd.
PARAMS = {
    "beta_pa": ("beta_pa", K.P_BETA),
    "f_stick_n": ("f_stick_n", K.P_FST),
    "f_slip_n": ("f_slip_n", K.P_FSL),
    "stribeck_mps": ("stribeck_mps", K.P_ASTR),
    "viscous_nspm": ("viscous_nspm", K.P_D),
    "cd_w_m": (None, K.P_KV),
}
DEFAULT_PARAMS = tuple(PARAMS)


@dataclass
class Identification:
    plant: PlantParams          # the start plant with the estimates
    estimates: dict             # name -> value (SI; cd_w_m = Cd*w in m)
    std_errors: dict            # name -> standard error (same units)
    start: dict                 # name -> start value
    rms: float                  # RMS residual in sensor-noise units at the optimum
    rms_start: float
    rms_si: dict                # per signal: RMS error (Pa, Pa, m)
    n_residuals: int
    n_segments: int
    nfev: int
    seconds: float
    message: str


def identify(batch, plant: PlantParams, substep_s: float, params=DEFAULT_PARAMS,
             horizon_s: float = 0.2, skip_s: float = 0.02, v_half: int = 10,
             pressure_sigma_pa: float = 2.0e4, encoder_step_m: float = 3.0e-5,
             max_nfev: int = 200, t_from_s: float = 0.0, progress: bool = False) -> Identification:
    """Fit `params` (names of `PARAMS`) of `plant` to the healthy recording `batch`
    (``progress``: a bar over the model's simulations on stderr)."""
    t0 = time.perf_counter()
    for p in params:
        if p not in PARAMS:
            raise ConfigError("identify.params", p, f"unknown (one of {', '.join(PARAMS)})")
    dt = batch.dt_s
    H = max(4, int(round(horizon_s / dt)))
    skip = int(round(skip_s / dt))
    first = max(v_half, int(math.ceil(t_from_s / dt)))
    k, n = batch.n_trials, batch.n_samples
    starts = [(i, s) for i in range(k) for s in range(first, n - H - v_half, H)]
    if not starts:
        raise ConfigError("data", "recording", f"shorter than one identification segment ({horizon_s} s)")
    S = len(starts)
    ti = np.array([i for i, _ in starts])
    si = np.array([s for _, s in starts])
    cols = si[:, None] + np.arange(H)[None, :]
    u = np.asarray(batch.u_v, np.float64)[ti[:, None], cols]
    meas = {c: np.asarray(getattr(batch, c), np.float64)[ti[:, None], cols] for c in ("p1_pa", "p2_pa", "x_m")}
    x_all = np.asarray(batch.x_m, np.float64)
    v0 = (x_all[ti, si + v_half] - x_all[ti, si - v_half]) / (2 * v_half * dt)
    y0 = np.zeros((S, 6))
    y0[:, 0] = plant.valve_gain_mpv * u[:, 0]
    y0[:, 2] = meas["p1_pa"][:, 0]
    y0[:, 3] = meas["p2_pa"][:, 0]
    y0[:, 4] = np.clip(meas["x_m"][:, 0], plant.x_min_m, plant.x_max_m)
    y0[:, 5] = v0
    leaks = np.zeros((S, 1, K.N_LEAKF))
    base = pack_params(plant)
    start = {p: float(base[PARAMS[p][1]]) for p in params}
    kv_per_cdw = math.sqrt(2.0 / plant.rho_kgpm3)
    if "cd_w_m" in start:
        start["cd_w_m"] = plant.cd * plant.w_m
    idx = [PARAMS[p][1] for p in params]
    scale = np.array([kv_per_cdw if p == "cd_w_m" else 1.0 for p in params])
    theta0 = np.log(np.array([start[p] for p in params]))
    sig_x = max(encoder_step_m / math.sqrt(12.0), 1e-7)
    sig_p = max(pressure_sigma_pa, 1.0)
    w = np.array([1.0 / sig_p, 1.0 / sig_p, 1.0 / sig_x])
    rec = np.empty((S, 5, H))
    flows = np.empty((S, 3, H))
    state = np.empty((S, 1))

    def simulate(theta):
        P = np.broadcast_to(base, (S, base.size)).copy()
        P[:, idx] = np.exp(theta) * scale
        if P[0, K.P_FST] < P[0, K.P_FSL]:  # the kernel's friction law needs f_st >= f_sl
            P[:, K.P_FST] = P[:, K.P_FSL]
        K.simulate_batch(u, dt, substep_s, P, leaks, y0, rec, flows, state)
        return rec

    # each least-squares iteration simulates the model once, and once more per parameter for
    # its finite-difference Jacobian: at most max_nfev * (1 + len(params)) simulations
    shown = bar(max_nfev * (1 + len(params)), "identification: model simulations (at most)",
                enabled=progress, unit="sim")

    def residual(theta):
        shown.update(1)
        r = simulate(theta)
        parts = [(r[:, 1, skip:] - meas["p1_pa"][:, skip:]) * w[0],
                 (r[:, 2, skip:] - meas["p2_pa"][:, skip:]) * w[1],
                 (r[:, 3, skip:] - meas["x_m"][:, skip:]) * w[2]]
        out = np.concatenate([p.ravel() for p in parts])
        return np.where(np.isfinite(out), out, 1e6)

    r0 = residual(theta0)
    # one BLAS thread: the solver's products would otherwise depend on the thread count in
    # their last bits, and so would the identified plant
    with threadpool_limits(limits=1, user_api="blas"):
        fit = least_squares(residual, theta0, method="trf", x_scale=1.0, diff_step=1e-4,
                            max_nfev=max_nfev, xtol=1e-10, ftol=1e-10, gtol=1e-10)
    shown.close()
    est = np.exp(fit.x)
    m, q = fit.fun.size, fit.x.size
    s2 = float(fit.fun @ fit.fun) / max(1, m - q)
    try:
        cov = np.linalg.inv(fit.jac.T @ fit.jac) * s2
        se_log = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        se_log = np.full(q, np.nan)
    estimates = {p: float(v) for p, v in zip(params, est)}
    std_errors = {p: float(v * s) for p, v, s in zip(params, est, se_log)}
    changes = {PARAMS[p][0]: estimates[p] for p in params if PARAMS[p][0]}
    if "cd_w_m" in estimates:
        changes["w_m"] = estimates["cd_w_m"] / plant.cd
    if changes.get("f_stick_n", plant.f_stick_n) < changes.get("f_slip_n", plant.f_slip_n):
        changes["f_stick_n"] = changes.get("f_slip_n", plant.f_slip_n)
    fitted = plant.replace(**changes)
    r = simulate(fit.x)
    rms_si = {c: float(np.sqrt(np.mean((r[:, j, skip:] - meas[c][:, skip:]) ** 2)))
              for j, c in ((1, "p1_pa"), (2, "p2_pa"), (3, "x_m"))}
    return Identification(plant=fitted, estimates=estimates, std_errors=std_errors, start=start,
                          rms=float(np.sqrt(np.mean(fit.fun ** 2))),
                          rms_start=float(np.sqrt(np.mean(r0 ** 2))), rms_si=rms_si,
                          n_residuals=int(m), n_segments=S, nfev=int(fit.nfev),
                          seconds=time.perf_counter() - t0, message=str(fit.message))


def plant_yaml(result: Identification, source: str) -> str:
    """A plant file (`plant_file=`) with the estimates, their standard errors and the fit in
    its header comments."""
    lines = [f"# Identified by `python -m benchmark task=identify` from {source}",
             f"# least squares on 0.2 s prediction segments: {result.n_segments} segments, "
             f"{result.n_residuals} residuals, {result.nfev} evaluations, {result.seconds:.1f} s",
             f"# RMS residual (sensor-noise units): start {result.rms_start:.4g}, fit {result.rms:.4g}; "
             + ", ".join(f"{k} {v:.4g}" for k, v in result.rms_si.items()),
             "# estimate +- standard error (start value):"]
    poor = []
    for p, v in result.estimates.items():
        se = result.std_errors[p]
        flag = ""
        if not (se < 0.5 * abs(v)):
            flag = "   <- not determined by this recording"
            poor.append(p)
        lines.append(f"#   {p}: {v:.6g} +- {se:.3g} ({result.start[p]:.6g}){flag}")
    if poor:
        lines.append(f"# {', '.join(poor)}: standard error above half the estimate; such parameters "
                     "trade off against each other (e.g. with a large Stribeck velocity, f_sl, a "
                     "and d act almost only through the friction curve's slope), so only their "
                     "combined friction force is identified")
    d = result.plant.to_dict()
    for key, v in d.items():
        lines.append(f"{key}: {v!r}" if key != "name" else f"name: {v}")
    return "\n".join(lines) + "\n"


def run_identify(job):
    batch = load_job_recordings(job, job.data)
    healthy = ~batch.trials["labelled"].to_numpy(bool) | (batch.trials["fault_kind"] == "none").to_numpy()
    if not healthy.all():
        i = int(np.flatnonzero(~healthy)[0])
        raise ConfigError("data", batch.trials["source"].iloc[i],
                          f"trial {batch.trials['trial'].iloc[i]} is labelled faulty: identify needs healthy recordings")
    noise = job.scenario.noise
    res = identify(batch, job.plant, job.scenario.substep_s,
                   pressure_sigma_pa=noise.pressure_sigma_pa or 2e4,
                   encoder_step_m=noise.encoder_step_m or 3e-5, progress=job.progress)
    out = Path(job.out)
    make_parent(out)
    name = out.stem
    res.plant = res.plant.replace(name=name)
    text = plant_yaml(res, ",".join(map(str, job.data)))
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    side = out.with_suffix(".identify.json")
    side.write_text(json.dumps({"estimates": res.estimates, "std_errors": res.std_errors,
                                "start": res.start, "rms": res.rms, "rms_start": res.rms_start,
                                "rms_si": res.rms_si, "n_segments": res.n_segments,
                                "nfev": res.nfev, "seconds": res.seconds, "message": res.message},
                               indent=2))
    print(text, end="")
    print(f"wrote {out} and {side}", file=sys.stderr)
    return str(out)
