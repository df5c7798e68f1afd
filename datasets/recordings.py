"""Recordings from a real rig (or another simulator) as the `TrialBatch` the simulator makes.

The recording format (CSV or Parquet, one row per sample, SI units):

- required columns `t_s, u_v, x_m, p1_pa, p2_pa` (time s, valve input V, ram position m,
  chamber pressures Pa);
- optional `ps_pa`: the measured supply pressure (Pa) of an added transducer, checked as the
  chamber pressures are (finite, in Pa, within the range) and carried as `TrialBatch.ps_pa`;
- optional `trial`: several recordings in one file, one id per recording (rows of a trial in
  time order; trials need not be contiguous);
- optional labels for scoring: `label` (per-sample int code 0..7, `datasets.faults.ALL_KINDS`),
  `fault_kind` (per trial), `coefficient_m3pspa`, `onset_s`. A trial with none of these is
  *unlabelled*: `fault_kind` is the empty string and `labelled` is False in `trials`.

The export of `task=export` is a valid recording (its truth columns are used only to give
`mean_leak_lpm`).

Checks (each a one-line `ConfigError` naming the file, the column and the first bad row;
rows are counted from 1, the first data row after the header): a missing column; NaN or
infinite values; time not strictly increasing; a sample rate off the nominal one by more than
`RATE_TOL` (1%), or a gap of more than 1.5 sample periods (within the tolerance the recording
is linearly resampled onto the nominal grid; a recording already on the grid, to 1e-6 of a
period, is used as is); magnitudes that say another unit (pressures in MPa, bar, psi or kPa,
position in mm); pressures outside `[pe - margin, ps + margin]` with margin
`PRESSURE_MARGIN` (10%) of `ps - pe`; positions outside the stroke by more than 10% of it; a
recording shorter than `min_duration_s` (the decision's reference window); a sample outside the
bad-sample bounds (`datasets.sample_bounds`, e.g. |u| above 11 V) in a recording that must be
clean. A file whose header names a column twice is refused naming the column. Labels: an
`onset_s` before the trial's start or at or after its last sample, and a
`coefficient_m3pspa` that is negative or not finite, are refused naming the column and the row.
`require_healthy` refuses a batch with a trial labelled faulty (recordings to calibrate on).

Recordings to monitor (``bad_samples="keep"``, what `task=evaluate data=` loads) may hold bad
samples (`datasets.sample_bounds`: a value not finite or physically impossible): each is kept,
stored as NaN in u_v, x_m, p1_pa and p2_pa, for the detector to skip (`methods.bad_samples`),
exactly as a stream of the same lines is monitored. A row whose time is not finite is a bad
sample in the next slot of the grid (the previous row's time plus one period). The checks of
units, rate and length then apply to the good samples, the range checks above are replaced
by the bad-sample bounds, and a trial with no good sample is refused. `trials` counts each
trial's bad samples (``n_bad_samples``). Calibration and identification recordings
(``bad_samples="refuse"``, the default) must be clean.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .batch import TrialBatch
from .errors import ConfigError
from . import faults as _faults
from .sample_bounds import bad_sample_mask, sample_bounds, why_bad

KINDS = getattr(_faults, "ALL_KINDS", _faults.KINDS)  # leak kinds, then the non-leak kinds (sensor biases, supply drop)

REQUIRED = ("t_s", "u_v", "x_m", "p1_pa", "p2_pa")
OPTIONAL = ("ps_pa",)  # an added sensor's channel (datasets.batch.OPTIONAL_MEASURED)
PRESSURES = ("p1_pa", "p2_pa", "ps_pa")
LABEL_COLUMNS = ("label", "fault_kind", "coefficient_m3pspa", "onset_s")
FLOW_COLUMNS = ("q_el1_m3ps", "q_el2_m3ps", "q_i_m3ps")
RATE_TOL = 0.01         # relative deviation of the sample rate that is resampled, not refused
MAX_GAP = 1.5           # largest sample interval, in nominal periods
ON_GRID = 1e-6          # |t - t_nominal| below this many periods: no resampling
PRESSURE_MARGIN = 0.10  # fraction of ps - pe allowed outside [pe, ps]
POSITION_MARGIN = 0.10  # fraction of the stroke allowed outside [x_min, x_max]
M3PS_TO_LPM = 6.0e4
BAD_SAMPLE_MODES = ("refuse", "keep")
PSI_PA = 6894.757


def _err(path, column, row, why):
    return ConfigError("data", str(path), f"column {column}, row {row}: {why}")


def read_table(path) -> pd.DataFrame:
    """The raw table of a .csv or .parquet file (pyarrow for Parquet, pandas' C engine for CSV)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError("data", str(path), "is a directory (give a .csv or .parquet file)")
    if not path.exists():
        raise ConfigError("data", str(path), "no such file")  # renamed to `key` by load_recording
    if path.suffix not in (".parquet", ".csv"):
        raise ConfigError("data", str(path), "must end in .csv or .parquet")
    try:
        if path.suffix == ".parquet":
            import pyarrow.parquet as pq

            _check_unique_columns(path, pq.read_schema(path).names)  # pyarrow reads none of them
            return pq.read_table(path).to_pandas()
        df = pd.read_csv(path, engine="c", low_memory=False)
        # pandas renames a repeated name (p1_pa, p1_pa.1): the header as written tells
        _check_unique_columns(path, pd.read_csv(path, engine="c", header=None, nrows=1,
                                                dtype=str).iloc[0].tolist())
        return df
    except ConfigError:
        raise
    except Exception as e:  # noqa: BLE001
        raise ConfigError("data", str(path), f"cannot read: {str(e).splitlines()[0]}") from None


def _check_unique_columns(path, names) -> None:
    """ConfigError naming the first column name the header holds more than once: which of the
    columns is the signal cannot be told."""
    names = [str(n) for n in names]
    for i, name in enumerate(names):
        if name in names[:i]:
            first = names.index(name)
            raise ConfigError("data", str(path), f"column {name}: named twice in the header "
                              f"(columns {first + 1} and {i + 1})")


def _check_trial_ids(path, ids) -> None:
    """Trial ids are written into tables and file names: no missing id, no control character."""
    text = pd.Series(ids, dtype=object)
    missing = text.isna().to_numpy()
    if missing.any():
        raise _err(path, "trial", int(np.flatnonzero(missing)[0]) + 1, "missing trial id")
    if text.map(type).eq(str).any():
        bad = text.astype(str).str.contains(r"[\x00-\x1f\x7f]", regex=True).to_numpy()
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise _err(path, "trial", i + 1, f"trial id {str(ids[i])!r} contains a control character")


def _numeric(df, path, col) -> np.ndarray:
    try:
        a = pd.to_numeric(df[col], errors="raise").to_numpy(dtype=np.float64)
    except (ValueError, TypeError):
        bad = pd.to_numeric(df[col], errors="coerce").isna() & df[col].notna()
        row = int(np.flatnonzero(bad.to_numpy())[0]) + 1 if bad.any() else 1
        raise _err(path, col, row, f"not a number: {df[col].iloc[row - 1]!r}") from None
    return a


def _unit_check(path, col, a, rows, lo, hi, scales):
    """If every |value| fits a smaller unit's range, name that unit."""
    peak_i = int(np.argmax(np.abs(a)))
    peak = abs(float(a[peak_i]))
    if peak > hi:
        return None
    for unit, scale in scales:
        if peak <= hi / scale and peak > 0:
            return _err(path, col, int(rows[peak_i]),
                        f"peak |value| {peak:g} looks like {unit}, not SI (multiply by {scale:g})")
    return None


def _fill_times(path, tid, t, rows, dt):
    """t (n,) with each non-finite time set to the slot after the last finite one before it
    (before the first finite time: the slots before it), at period dt."""
    finite = np.isfinite(t)
    if finite.all():
        return t
    if not finite.any():
        raise _err(path, "t_s", int(rows[0]), f"trial {tid} has no finite time")
    j = np.arange(t.size)
    last = np.maximum.accumulate(np.where(finite, j, -1))
    first = int(np.flatnonzero(finite)[0])
    t = t.copy()
    lead = last < 0
    t[lead] = t[first] - (first - j[lead]) * dt
    rest = ~finite & ~lead
    t[rest] = t[last[rest]] + (j[rest] - last[rest]) * dt
    return t


def _check_trial(path, tid, t, sig, rows, plant, sample_rate_hz, min_duration_s, good=None):
    """Validate one trial's arrays (t (n,), sig dict of (n,)); raise on the first problem.
    ``good`` (n,) bool: the good samples of a recording that keeps its bad samples (their
    values are not checked and the range checks are the bad-sample bounds'); None: every
    sample must pass."""
    extra = tuple(c for c in OPTIONAL if c in sig)
    if good is None:
        for col in REQUIRED + extra:
            a = t if col == "t_s" else sig[col]
            bad = ~np.isfinite(a)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise _err(path, col, int(rows[i]), f"value {a[i]:g} is not finite")
        rows_good = rows
    else:
        if not good.any():
            raise _err(path, "p1_pa", int(rows[0]), f"trial {tid} has no good sample "
                       "(every sample is non-finite or outside the physical bounds)")
        sig = {c: v[good] for c, v in sig.items()}
        rows_good = rows[good]
        for col in extra:  # the bad-sample bounds judge the paper's channels only
            bad = ~np.isfinite(sig[col])
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise _err(path, col, int(rows_good[i]), f"value {sig[col][i]:g} is not finite")
    dt_nom = 1.0 / sample_rate_hz
    n = t.shape[0]
    if n < 2:
        raise _err(path, "t_s", int(rows[0]), f"trial {tid} has fewer than 2 samples")
    d = np.diff(t)
    bad = d <= 0
    if bad.any():
        i = int(np.flatnonzero(bad)[0]) + 1
        raise _err(path, "t_s", int(rows[i]), f"time not increasing ({t[i - 1]:g} then {t[i]:g})")
    rate = (n - 1) / (t[-1] - t[0])
    if abs(rate / sample_rate_hz - 1.0) > RATE_TOL:
        raise _err(path, "t_s", int(rows[1]),
                   f"sample rate {rate:.6g} Hz is off the nominal {sample_rate_hz:g} Hz by more "
                   f"than {RATE_TOL:.0%} (set scenario.sample_rate_hz)")
    gap = d > MAX_GAP * dt_nom
    if gap.any():
        i = int(np.flatnonzero(gap)[0]) + 1
        raise _err(path, "t_s", int(rows[i]), f"gap of {d[i - 1]:.6g} s (> {MAX_GAP} sample periods)")
    duration = (t[-1] - t[0]) + dt_nom
    if duration < min_duration_s:
        raise _err(path, "t_s", int(rows[-1]),
                   f"trial {tid} lasts {duration:g} s, shorter than the reference window "
                   f"(needs >= {min_duration_s:g} s)")
    # units before ranges: a pressure in bar lies inside the Pa range but is far too small
    rows = rows_good
    span = plant.ps_pa - plant.pe_pa
    p_lo, p_hi = plant.pe_pa - PRESSURE_MARGIN * span, plant.ps_pa + PRESSURE_MARGIN * span
    pressures = [c for c in PRESSURES if c in sig]
    for col in pressures:
        e = _unit_check(path, col, sig[col], rows, p_lo, p_hi,
                        (("MPa", 1e6), ("bar", 1e5), ("psi", PSI_PA), ("kPa", 1e3)))
        if e is None and np.abs(sig[col]).max() <= span * 1e-3:
            e = _err(path, col, int(rows[0]), "pressures near zero throughout: not in Pa?")
        if e is not None:
            raise e
    for col in pressures:
        if good is not None and col in REQUIRED:
            continue  # the bad-sample bounds took the samples outside the range out
        a = sig[col]
        if np.abs(a).max() > 1e3 * p_hi:
            i = int(np.argmax(np.abs(a)))
            raise _err(path, col, int(rows[i]), f"value {a[i]:g} looks like mPa or another unit, not Pa")
        bad = (a < p_lo) | (a > p_hi)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise _err(path, col, int(rows[i]),
                       f"pressure {a[i]:g} Pa outside [pe - margin, ps + margin] = [{p_lo:g}, {p_hi:g}]")
    stroke = plant.x_max_m - plant.x_min_m
    x_lo, x_hi = plant.x_min_m - POSITION_MARGIN * stroke, plant.x_max_m + POSITION_MARGIN * stroke
    x = sig["x_m"]
    peak_i = int(np.argmax(np.abs(x)))
    peak = abs(float(x[peak_i]))
    if peak > x_hi and peak <= 1e3 * x_hi:
        raise _err(path, "x_m", int(rows[peak_i]),
                   f"peak |value| {peak:g} looks like mm, not m (divide by 1000)")
    bad = (x < x_lo) | (x > x_hi)
    if bad.any() and good is None:
        i = int(np.flatnonzero(bad)[0])
        raise _err(path, "x_m", int(rows[i]),
                   f"position {x[i]:g} m outside the stroke [{x_lo:g}, {x_hi:g}] (with margin)")
    if good is None:
        _check_clean(path, sig, rows, plant)


def _check_clean(path, sig, rows, plant) -> None:
    """A recording that must be clean holds no bad sample (`datasets.sample_bounds`): the
    checks above bound pressures and positions, this also the input |u|."""
    bounds = sample_bounds(plant)
    bad = bad_sample_mask(bounds, *(sig[c] for c in REQUIRED[1:]))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        why = why_bad(bounds, *(sig[c][i] for c in REQUIRED[1:]))
        raise _err(path, why.split("=", 1)[0], int(rows[i]),
                   f"{why}: a bad sample (this recording must be clean)")


def _check_onset(path, tid, onset: float, row: int, end_s: float) -> None:
    """A labelled onset (s from the trial's first sample; NaN: none) lies within the trial: a
    leak that starts at or after the last sample leaves none faulty, and its trial would be
    scored as healthy with an early alarm."""
    if np.isfinite(onset) and not 0.0 <= onset < end_s:
        raise _err(path, "onset_s", row, f"onset {onset:g} s is outside trial {tid} "
                   f"(its samples span 0 to {end_s:g} s from its first)")
    if np.isinf(onset):
        raise _err(path, "onset_s", row, f"onset {onset:g} s is not finite")


def _trial_labels(path, tid, part: pd.DataFrame, rows, t_rel) -> dict:
    """fault_kind, coefficient, onset and the per-sample label of one trial (unlabelled: '')."""
    have = [c for c in LABEL_COLUMNS if c in part.columns]
    if not have:
        return {"labelled": False, "fault_kind": "", "coefficient_m3pspa": np.nan,
                "onset_s": np.nan, "label": None}
    label = None
    if "label" in part.columns:
        label = _numeric(part, path, "label")
        bad = ~np.isin(label, np.arange(len(KINDS)))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise _err(path, "label", int(rows[i]), f"label {label[i]:g} is not one of 0..{len(KINDS) - 1}")
        label = label.astype(np.int8)
    kind = None
    if "fault_kind" in part.columns:
        kinds = part["fault_kind"].astype(str).to_numpy()
        bad = ~np.isin(kinds, KINDS)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise _err(path, "fault_kind", int(rows[i]), f"{kinds[i]!r} is not one of {', '.join(KINDS)}")
        u = pd.unique(kinds)
        if len(u) > 1:
            i = int(np.flatnonzero(kinds != kinds[0])[0])
            raise _err(path, "fault_kind", int(rows[i]), f"trial {tid} has more than one fault_kind")
        kind = str(u[0])
    onset = np.nan
    if "onset_s" in part.columns:
        o = _numeric(part, path, "onset_s")
        onset = float(o[0])
        _check_onset(path, tid, onset, int(rows[0]), float(t_rel[-1]))
    if label is not None:
        nz = np.flatnonzero(label)
        if kind is None:
            kind = KINDS[int(label[nz[0]])] if nz.size else "none"
        if not np.isfinite(onset) and nz.size:
            onset = float(t_rel[nz[0]])
    kind = kind or "none"
    if kind == "none":
        onset = np.nan
    if label is None:
        label = np.zeros(len(t_rel), np.int8)
        if kind != "none" and np.isfinite(onset):
            label[t_rel >= onset] = KINDS.index(kind)
    coef = np.nan
    if "coefficient_m3pspa" in part.columns:
        coef = float(_numeric(part, path, "coefficient_m3pspa")[0])
        if not (np.isfinite(coef) and coef >= 0):  # a size scored against the method's estimate
            raise _err(path, "coefficient_m3pspa", int(rows[0]),
                       f"coefficient {coef:g} m^3/(s Pa) must be finite and >= 0")
    if kind == "none":
        coef = 0.0 if np.isnan(coef) else coef
    return {"labelled": True, "fault_kind": kind, "coefficient_m3pspa": coef, "onset_s": onset,
            "label": label}


def load_recording(path, plant, sample_rate_hz: float = 1000.0, min_duration_s: float = 0.0,
                   frame: pd.DataFrame | None = None, key: str = "data",
                   bad_samples: str = "refuse") -> TrialBatch:
    """See `_load_recording`; errors name `key` (the config key the path came from);
    ``bad_samples`` 'refuse' (every sample must pass the checks) or 'keep' (module doc)."""
    if bad_samples not in BAD_SAMPLE_MODES:
        raise ValueError(f"bad_samples must be one of {BAD_SAMPLE_MODES}, not {bad_samples!r}")
    try:
        return _load_recording(path, plant, sample_rate_hz, min_duration_s, frame,
                               bad_samples == "keep")
    except ConfigError as e:
        if key != "data" and e.key == "data":
            raise ConfigError(key, e.value, e.why) from None
        raise


def _load_recording(path, plant, sample_rate_hz: float = 1000.0, min_duration_s: float = 0.0,
                    frame: pd.DataFrame | None = None, keep_bad: bool = False) -> TrialBatch:
    """Load, check and (when needed) resample a recording into a `TrialBatch`.

    plant: the `PlantParams` whose ps/pe and stroke bound the values; sample_rate_hz: the
    nominal rate; min_duration_s: the shortest acceptable trial (the reference window's end).
    Trials of different lengths are cut to the shortest (a `TrialBatch` shares one time axis).
    Measured signals are stored as float32, like the simulator's; time is `arange(n) * dt`.
    `trials` has the simulator's columns (seed, role, index = -1 or NaN where unknown;
    drawn deviations NaN) plus `source`, `trial`, `labelled`, `t0_s`, `resampled`.
    """
    path = Path(path)
    df = read_table(path) if frame is None else frame
    _check_unique_columns(path, df.columns)
    for col in REQUIRED:
        if col not in df.columns:
            raise _err(path, col, 1, f"missing column (needs {', '.join(REQUIRED)})")
    if len(df) == 0:
        raise _err(path, "t_s", 1, "no rows")
    present = tuple(c for c in OPTIONAL if c in df.columns)
    cols = {c: _numeric(df, path, c) for c in REQUIRED + present}
    if "trial" in df.columns:
        tid_all = df["trial"].to_numpy()
        _check_trial_ids(path, tid_all)
        codes, uniq = pd.factorize(tid_all, sort=False)
        order = np.argsort(codes, kind="stable")
        bounds = np.flatnonzero(np.diff(codes[order])) + 1
        groups = np.split(order, bounds)
        ids = list(uniq)
    else:
        groups = [np.arange(len(df))]
        ids = [0]
    dt = 1.0 / sample_rate_hz
    bounds = sample_bounds(plant)
    trials, sigs, labels = [], [], []
    for tid, idx in zip(ids, groups):
        contiguous = idx[-1] - idx[0] + 1 == idx.size
        sl = slice(idx[0], idx[-1] + 1) if contiguous else idx
        rows = idx + 1
        t = cols["t_s"][sl]
        sig = {c: cols[c][sl] for c in REQUIRED[1:] + present}
        good = None
        if keep_bad:
            good = np.isfinite(t) & ~bad_sample_mask(bounds, *(sig[c] for c in REQUIRED[1:]))
            t = _fill_times(path, tid, t, rows, dt)
        _check_trial(path, tid, t, sig, rows, plant, sample_rate_hz, min_duration_s, good)
        if good is not None and not good.all():
            sig = {c: np.where(good, v, np.nan) for c, v in sig.items()}
        n_grid = int(np.floor((t[-1] - t[0]) / dt * (1 + 1e-9))) + 1
        t_nom = t[0] + np.arange(n_grid) * dt
        on_grid = n_grid == t.size and np.max(np.abs(t - t_nom)) <= ON_GRID * dt
        if not on_grid:
            sig = {c: np.interp(t_nom, t, v) for c, v in sig.items()}
        t_rel = np.arange(n_grid) * dt
        part = df.iloc[sl] if any(c in df.columns for c in LABEL_COLUMNS + FLOW_COLUMNS) else df.iloc[:0]
        lab = _trial_labels(path, tid, part, rows, t - t[0])
        label = lab.pop("label")
        if label is not None and not on_grid:  # nearest earlier sample's label
            j = np.clip(np.searchsorted(t, t_nom, side="right") - 1, 0, t.size - 1)
            label = label[j]
        mean_lpm = np.nan
        if lab["labelled"] and all(c in part.columns for c in FLOW_COLUMNS):
            q = np.abs(part[list(FLOW_COLUMNS)].to_numpy(np.float64)).sum(axis=1)
            after = (t - t[0]) >= lab["onset_s"] if np.isfinite(lab["onset_s"]) else np.zeros(t.size, bool)
            mean_lpm = float(q[after].mean() * M3PS_TO_LPM) if after.any() else 0.0
        seed = -1
        if "seed" in df.columns:
            try:
                seed = int(df["seed"].iloc[idx[0]])
            except (ValueError, TypeError):
                seed = -1
        try:
            index = int(tid)
        except (ValueError, TypeError):
            index = len(trials)
        trials.append({"seed": seed, "role": -1, "index": index,
                       "x0_m": float(sig["x_m"][np.argmax(np.isfinite(sig["x_m"]))]),
                       "beta_pa": np.nan,
                       "friction_factor": np.nan, "ps_pa": np.nan, **lab,
                       "profile": "", "law": "", "n_leaks": np.nan,
                       "mean_leak_lpm": mean_lpm, "end_stop_s": np.nan,
                       "source": str(path), "trial": str(tid), "t0_s": float(t[0]),
                       "resampled": not on_grid,
                       "n_bad_samples": int(np.isnan(sig["p1_pa"]).sum()) if keep_bad else 0})
        sigs.append(sig)
        labels.append(label if label is not None else np.zeros(n_grid, np.int8))
    n = min(s["u_v"].shape[0] for s in sigs)
    stack = lambda c: np.stack([s[c][:n] for s in sigs]).astype(np.float32)  # noqa: E731
    label = np.stack([lb[:n] for lb in labels])
    order = ["seed", "role", "index", "x0_m", "beta_pa", "friction_factor", "ps_pa", "fault_kind",
             "coefficient_m3pspa", "onset_s", "profile", "law", "n_leaks", "mean_leak_lpm",
             "end_stop_s", "labelled", "source", "trial", "t0_s", "resampled", "n_bad_samples"]
    table = pd.DataFrame(trials)[order]
    return TrialBatch(np.arange(n) * dt, stack("u_v"), stack("x_m"), stack("p1_pa"),
                      stack("p2_pa"), label, table, ps_pa=stack("ps_pa") if "ps_pa" in present else None)


_MEMO: dict = {}  # the last few loads, so a file checked at validation is not read twice
_MEMO_SIZE = 4


def _memo_load(path, plant, sample_rate_hz, min_duration_s, key="data",
               bad_samples="refuse") -> TrialBatch:
    """`load_recording` of an unchanged file served from `_MEMO`; errors name `key`."""
    try:
        st = Path(path).stat()
    except OSError:
        raise ConfigError(key, str(path), "no such file") from None
    memo_key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size, plant,
                float(sample_rate_hz), float(min_duration_s), bad_samples)
    if memo_key not in _MEMO:
        batch = load_recording(path, plant, sample_rate_hz, min_duration_s, key=key,
                               bad_samples=bad_samples)
        while len(_MEMO) >= _MEMO_SIZE:
            _MEMO.pop(next(iter(_MEMO)))
        _MEMO[memo_key] = batch
    return _MEMO[memo_key]


def load_recordings(paths, plant, sample_rate_hz=1000.0, min_duration_s=0.0,
                    key: str = "data", bad_samples: str = "refuse") -> TrialBatch:
    """Several files (a path, or a comma-separated string or list of paths) as one batch.

    A file loaded again unchanged (same size and mtime) with the same arguments is served from
    a small in-process memo (the CLI checks recordings before Hydra starts, then the job uses
    them); treat the returned batch as read-only.
    """
    if isinstance(paths, (str, Path)):
        paths = [p for p in str(paths).split(",") if p]
    parts = [_memo_load(p, plant, sample_rate_hz, min_duration_s, key, bad_samples) for p in paths]
    if len(parts) == 1:
        return parts[0]
    with_ps = [p.ps_pa is not None for p in parts]
    if any(with_ps) and not all(with_ps):
        odd = paths[with_ps.index(not with_ps[0])]
        raise ConfigError(key, str(odd), f"{'has' if with_ps[0] is False else 'lacks'} a ps_pa column "
                          f"that {paths[0]} {'lacks' if with_ps[0] is False else 'has'} "
                          "(recordings evaluated together share their sensors)")
    n = min(p.n_samples for p in parts)
    cut = [TrialBatch(p.t_s[:n], p.u_v[:, :n], p.x_m[:, :n], p.p1_pa[:, :n], p.p2_pa[:, :n],
                      p.label[:, :n], p.trials, ps_pa=None if p.ps_pa is None else p.ps_pa[:, :n])
           for p in parts]
    return TrialBatch.concat(cut)


def require_healthy(batch: TrialBatch, key: str = "calibration_data") -> None:
    """ConfigError (`key`, the file) naming the first trial of `batch` labelled with a fault:
    recordings to calibrate on must be healthy (a fault in them would raise the threshold)."""
    tr = batch.trials
    faulty = tr["labelled"].to_numpy(bool) & (tr["fault_kind"] != "none").to_numpy()
    if faulty.any():
        i = int(np.flatnonzero(faulty)[0])
        raise ConfigError(key, str(tr["source"].iloc[i]),
                          f"trial {tr['trial'].iloc[i]} is labelled {tr['fault_kind'].iloc[i]}: "
                          "calibration recordings must be healthy")
