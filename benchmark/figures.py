"""Trial figures of a job (`figures/trial_<kind>_<index>.png`), in the manner of the paper's
Figs. 6-8: per chamber, the measured and the estimated pressure, the residual, and the
decision statistic with its alarm level, the leak onset and the counted alarm runs marked.

What a figure says, so that it agrees with the console and `trials.csv`:

- the title names the method and rule, the fault, its size (the trial's true mean leak flow in
  L/min and its coefficient) and the trial's outcome as `trials.csv` has it (detected at, delay,
  isolated kind; or false/early alarms);
- alarms are drawn as *counted runs* (`benchmark.metrics.counted_runs`: a run of raw alarm
  samples from the monitoring start that held ``metrics.hold_s``), never as raw alarm samples,
  so a figure shows an alarm before the onset exactly when the trial has an early alarm;
- each run is marked on the statistic channel that is above its own alarm level during it
  (`StatisticView`), not on every panel;
- units follow the statistic: a moving average of |e| in kPa, CUSUM, GLR, chi-square and
  z-score statistics as dimensionless numbers, probabilities as probabilities.

matplotlib is imported inside the functions (`pyplot`, Agg backend): a job without figures
does not pay its start-up. Long trials are drawn decimated to at most `MAX_POINTS` points per
line, which keeps two trial figures of 40 s at 1 kHz well under a second to render.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmark.metrics import counted_runs
from benchmark.protocol import decision_windows
from datasets.faults import KINDS, NONLEAK_KINDS

__all__ = ["DPI", "MAX_POINTS", "STYLE", "StatisticView", "counted_run_mask", "paper_style",
           "pyplot", "residual_channels", "save_small_png", "shown_trials", "spans", "statistic_view", "timeline_figure",
           "trial_figure", "trial_title"]

DPI = 100
MAX_POINTS = 2000  # points per drawn line: enough for the eye at 100 dpi, cheap to render
STYLE = {"font.size": 10, "axes.titlesize": 10, "axes.labelsize": 9.5, "legend.fontsize": 8.5,
         "xtick.labelsize": 8.5, "ytick.labelsize": 8.5, "figure.titlesize": 11,
         "savefig.dpi": DPI, "figure.dpi": DPI, "axes.grid": True, "grid.alpha": 0.25,
         "legend.framealpha": 0.85, "path.simplify": True}
KPA = 1e-3  # kPa per Pa
MPA = 1e-6  # MPa per Pa
# the estimate a broad pale band, the measurement a thin dark line on it: both stay visible
MEASURED = dict(color="0.1", lw=0.45, alpha=0.85, zorder=3)
ESTIMATED = dict(color="C1", lw=2.4, alpha=0.6, zorder=2)
ONSET = dict(color="k", lw=0.9, ls=":")
LEVEL = dict(color="C3", lw=1.0, ls="--")
RUN = dict(color="C3", alpha=0.18, lw=0)
CAP_LEVELS = 8.0  # a statistic's axis stops at this many alarm levels (a CUSUM grows on)


def save_small_png(fig, path) -> Path:
    """``fig`` as a PNG of 256 colours at `DPI` (a third of the full-colour size; for the
    figures committed under results/, which stay small)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    buf.seek(0)
    with Image.open(buf) as im:
        im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(
            path, format="PNG", optimize=True)
    return Path(path)


def pyplot():
    """matplotlib.pyplot on the Agg backend with the benchmark's figure style (imported here,
    not at the top: matplotlib costs a second of start-up that a job without figures does not
    pay)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(STYLE)
    return plt


@dataclass(frozen=True)
class StatisticView:
    """How to draw a detector's statistic: ``panels`` is one list of (channel, label) per
    panel (two panels: chamber 1 and chamber 2; one: a full-width panel), ``unit`` the axis
    label's unit and ``scale`` the factor from the statistic's own unit to it; with
    ``relative`` a channel's alarm level is its mean over the reference window plus its
    threshold (a change from the trial's own level), else the threshold itself; ``alarm``
    (channel, label) is the combined alarm statistic when it is not one of the panels' own
    channels (drawn in a full-width panel of its own)."""

    name: str
    unit: str
    scale: float
    panels: list
    relative: bool = False
    alarm: tuple | None = None
    alarm_unit: str = ""
    notes: dict = field(default_factory=dict)


def statistic_view(rule: str | None, method: str | None, n_channels: int) -> StatisticView:
    """The `StatisticView` of a detector's statistic (k, n, ``n_channels``) by its decision
    rule's name (``ma``, ``cusum``, ``glr``, ``chi2``; ``none``/None for a method that decides
    on its own score) and its method's name."""
    signed = [[(0, "e1"), (2, "s1 = e1 sgn(p1 - p2)")], [(1, "e2"), (3, "s2 = e2 sgn(p1 - p2)")]]
    if rule == "ma":
        return StatisticView("moving average of |e|", "kPa", KPA,
                             [[(0, "moving average of |e1|")], [(1, "moving average of |e2|")]],
                             relative=True)
    if rule == "cusum":
        return StatisticView("CUSUM max(S+, S-)", "-", 1.0, signed,
                             alarm=(4, "largest CUSUM (alarm statistic)"), alarm_unit="-")
    if rule == "glr":
        return StatisticView("GLR", "-", 1.0, signed,
                             alarm=(4, "largest GLR (alarm statistic)"), alarm_unit="-")
    if rule == "chi2":
        return StatisticView("window mean of z", "-", 1.0, signed,
                             alarm=(4, "windowed NIS - its reference level (alarm statistic)"),
                             alarm_unit="-")
    if method == "ekf_aug" or (n_channels == 4 and method and "aug" in method):
        return StatisticView("z = k / sd(k)", "-", 1.0,
                             [[(0, "z of k_el1 (external_1)"), (1, "z of k_el2 (external_2)"),
                               (2, "z of k_i (internal)")]])
    if method == "mlp":
        return StatisticView("probability", "-", 1.0,
                             [[(0, "P(not healthy), smoothed")] +
                              [(2 + j, f"P({kind})") for j, kind in
                               enumerate(("external_1", "external_2", "internal"))
                               if 2 + j < n_channels]])
    if method == "residual_bank" and n_channels == 9:
        return StatisticView("|change of the mean| / scale", "-", 1.0,
                             [[(0, "r1 (chamber 1)"), (4, "r1 sgn(p1 - p2)")],
                              [(1, "r2 (chamber 2)"), (5, "r2 sgn(p1 - p2)")]],
                             alarm=(8, "z = max of the levels (alarm statistic)"),
                             alarm_unit="-")
    return StatisticView("statistic", "-", 1.0, [[(c, f"channel {c}") for c in range(n_channels)]])


def residual_channels(method: str | None) -> tuple:
    """The names of a registered method's `Detections.residual` channels (its tags), e.g.
    ('e1', 'e2') for the pressure residuals (Pa); () for an unknown method."""
    from benchmark import registry

    entry = registry.methods(include_plugins=True).get(method or "")
    return tuple(entry.channels) if entry is not None else ()


def counted_run_mask(alarm, t_s, hold_s: float, monitor_from_s: float) -> np.ndarray:
    """(n,) bool: the samples of one trial's counted alarm runs (`benchmark.metrics.counted_runs`
    of ``alarm (n,)``: from its start to its end, for every run confirmed after hold_s)."""
    runs = counted_runs(np.asarray(alarm, bool)[None, :], t_s, hold_s, monitor_from_s)
    start = runs.start[0]
    counted = np.unique(start[runs.confirmed[0]])
    return (start >= 0) & np.isin(start, counted)


def _num(v) -> float:
    """A row's value as a float: NaN for an empty cell (None, '', an unlabelled recording's)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


TITLE_CHARS = 105  # about what an 11.5 in wide figure holds at the title's font size


def wrapped_title(title: str, width: int = TITLE_CHARS) -> str:
    """``title`` on two lines when it is longer than ``width`` characters: broken after the
    last ": " (the trial's description before, its outcome after) that leaves the first line
    at most ``width`` long, else after the last ", " or space that does."""
    if len(title) <= width:
        return title
    for sep in (": ", ", ", " "):
        cut = title.rfind(sep, 0, width)
        if cut > 0:
            return title[:cut + len(sep)].rstrip() + "\n" + title[cut + len(sep):]
    return title


def trial_title(row, method: str, rule: str | None) -> str:
    """The figure's title: method/rule, the fault and its size, trial index and outcome."""
    who = method if rule in (None, "none", "") else f"{method} / {rule}"
    kind = row.get("fault_kind")
    onset = _num(row.get("onset_s"))
    if kind in (None, ""):
        what = f"unlabelled recording {row.get('trial', '')}".rstrip()
    elif kind == "none":
        what = "healthy trial"
    else:
        what = f"{kind}"
        lpm = _num(row.get("mean_leak_lpm"))
        coef = _num(row.get("coefficient_m3pspa"))
        if np.isfinite(lpm) and lpm > 0:
            what += f" leak of {lpm:.3g} L/min"
        if np.isfinite(coef) and coef > 0:
            what += f" (k = {coef:.3g} m³/(s·Pa))"
        size = _num(row.get("fault_size"))
        if kind in NONLEAK_KINDS and np.isfinite(size):
            unit = row.get("fault_size_unit")
            what += f" of {size:.3g}" + ("" if unit in (None, "", "1") else f" {unit}")
        if np.isfinite(onset):
            what += f" from {onset:g} s"
    head = f"{who}: {what}" + (f", trial {row['index']}" if kind not in (None, "") else "")
    status = row.get("status", "ok")
    if status not in (None, "ok"):
        return f"{head} (status {status}: no alarm)"
    first = _num(row.get("first_alarm_s"))
    if kind in (None, ""):
        iso = row.get("isolated_kind") or "no kind"
        return head + (f": first counted alarm at {first:.2f} s, isolated {iso}"
                       if np.isfinite(first) else ": no counted alarm")
    if kind == "none":
        n = int(_num(row.get("false_alarm")) if np.isfinite(_num(row.get("false_alarm"))) else 0)
        return head + (f": {n} false alarm{'s' if n > 1 else ''}, first at {first:.2f} s"
                       if n else ": no false alarm")
    out = []
    if str(row.get("early_alarm")).lower() == "true":
        out.append("early alarm before the onset")
    delay = _num(row.get("detection_delay_s"))
    # a non-leak fault's alarm is not a leak detection (benchmark.metrics)
    leak = kind not in NONLEAK_KINDS
    if np.isfinite(delay):
        iso = row.get("isolated_kind") or "no kind"
        out.append(f"{'detected' if leak else 'alarm'} at {onset + delay:.2f} s "
                   f"(delay {delay:.2f} s), isolated {iso}")
    else:
        out.append("not detected" if leak else "no alarm")
    return f"{head}: {'; '.join(out)}"


def _decimate(n: int) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / MAX_POINTS))))


def _mark_onset(axes, onset: float, label_axes=()) -> None:
    if not np.isfinite(onset):
        return
    for a in axes:
        a.axvline(onset, **ONSET)
    for a in label_axes:
        a.annotate(f"onset {onset:g} s", xy=(onset, 1.0), xycoords=("data", "axes fraction"),
                   xytext=(3, -3), textcoords="offset points", ha="left", va="top", fontsize=8.5)


def spans(mask) -> list:
    """(first, last) sample indices of each run of True in ``mask`` (n,)."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2], edges[1::2] - 1))


def _shade(ax, t, mask, color="C3", label=None) -> None:
    """Shade ``mask`` (decimated like the lines) over the whole height of ``ax``: one
    collection however many runs there are."""
    if mask.any():
        ax.fill_between(t, 0, 1, where=mask, transform=ax.get_xaxis_transform(), color=color,
                        alpha=RUN["alpha"], lw=0, label=label)


def _channel_level(stat, c, threshold, relative, ref_mask) -> float:
    """A channel's alarm level in the statistic's unit (NaN if it has none)."""
    if threshold is None or c >= len(threshold) or not np.isfinite(threshold[c]):
        return np.nan
    if not relative:
        return float(threshold[c])
    ref = stat[ref_mask, c]
    ref = ref[np.isfinite(ref)]
    return float(ref.mean() + threshold[c]) if ref.size else np.nan


def _statistic_panel(ax, t, sl, stat, channels, levels, runs, ylabel, scale) -> list:
    """Draw one trial's statistic ``channels`` [(channel, label)] on ``ax`` with their alarm
    ``levels`` (NaN: none) and the counted runs: shaded where a channel of the panel is above
    its level during a run (every run if no channel has a level) and, with several channels,
    a bar in the colour of each channel that is. Returns the values drawn (for the limits)."""
    channels = [(c, label) for c, label in channels if c < stat.shape[1]]
    colors = [f"C{j}" for j in range(len(channels))] if len(channels) > 1 else ["C0"]
    finite = [lv for lv in levels if np.isfinite(lv)]
    over_any = np.zeros(t.size, bool)
    bars = []
    for (c, label), color, level in zip(channels, colors, levels):
        ax.plot(t[sl], stat[sl, c] * scale, lw=0.9, color=color, label=label)
        if np.isfinite(level):
            with np.errstate(invalid="ignore"):
                over = runs & (stat[:, c] > level)
            over_any |= over
            bars.append((over, color))
    if finite and np.allclose(finite, finite[0]):  # one level for every channel
        ax.axhline(finite[0] * scale, label="alarm level", **LEVEL)
    else:
        for (c, label), color, level in zip(channels, colors, levels):
            if np.isfinite(level):
                ax.axhline(level * scale, color=color, lw=LEVEL["lw"], ls=LEVEL["ls"],
                           label=f"alarm level of {label}")
    _shade(ax, t[sl], (over_any if finite else runs)[sl], label="counted alarm run")
    if len(channels) > 1:
        for j, (over, color) in enumerate(bars):
            if over.any():
                y = np.where(over[sl], 0.015 + 0.035 * j, np.nan)
                ax.plot(t[sl], y, color=color, lw=4, solid_capstyle="butt",
                        transform=ax.get_xaxis_transform())
    ax.set_ylabel(ylabel)
    return [lv * scale for lv in finite]


def _legend_above(ax, ncol=5) -> None:
    """The panel's legend in a row above it, outside the data."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=ncol,
                  frameon=False, borderaxespad=0.1, handlelength=1.6, columnspacing=1.2)


def _limits(ax, values, keep=(), cap=CAP_LEVELS) -> None:
    """y-limits from the finite ``values`` (the monitored part: the start-up transient of a
    filter would squash the rest) and the levels ``keep``, with a margin; a statistic that
    grows far past its level (a CUSUM) is cut at ``cap`` times the level, so that the
    crossing stays readable, and its peak is written in the corner."""
    v = np.ravel(values)
    v = v[np.isfinite(v)]
    levels = np.asarray([k for k in keep if np.isfinite(k)], float)
    if not (v.size or levels.size):
        return
    lo = float(min(v.min() if v.size else np.inf, levels.min() if levels.size else np.inf))
    hi = float(max(v.max() if v.size else -np.inf, levels.max() if levels.size else -np.inf))
    top = levels.max() if levels.size else np.nan
    if np.isfinite(top) and top > 0 and hi > cap * top:
        ax.annotate(f"cut at {cap:g}x the alarm level; peak {hi:.3g}", xy=(1.0, 1.0),
                    xycoords="axes fraction", xytext=(-3, -3), textcoords="offset points",
                    ha="right", va="top", fontsize=8.5)
        hi = cap * top
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    ax.set_ylim(lo - pad, hi + 2.0 * pad)


def trial_figure(plt, t, batch, det, i: int, row, method: str, rule: str | None,
                 decision: dict, metrics_cfg: dict):
    """The figure of trial i (see the module doc); returns the matplotlib Figure."""
    n = t.size
    sl = _decimate(n)
    stat = np.asarray(det.statistic[i], dtype=np.float64)
    view = statistic_view(rule, method, stat.shape[1])
    _, r0, r1, t_mon = decision_windows(decision) if decision else (0.0, t[0], t[0], t[0])
    ref_mask = (t >= r0) & (t < r1)
    monitored = t >= t_mon
    runs = counted_run_mask(det.alarm[i], t, float(metrics_cfg.get("hold_s", 0.0)), t_mon)
    pressure_residual = residual_channels(method)[:2] == ("e1", "e2")
    wide = len(view.panels) == 1
    # pressures, the residuals, the statistic (per chamber, or one wide panel), the alarm's
    n_rows = 2 + int(pressure_residual) + int(not wide and view.alarm is not None)
    title = wrapped_title(trial_title(row, method, rule))
    extra = 0.22 * title.count("\n")  # in: one more title line
    height = 2.4 * n_rows + 0.9 + extra
    fig = plt.figure(figsize=(11.5, height))
    grid = fig.add_gridspec(n_rows, 2, left=0.08, right=0.985, bottom=0.5 / height,
                            top=1.0 - (0.72 + extra) / height, hspace=0.45, wspace=0.2)
    axes = []

    def add(r, c=None):
        ax = fig.add_subplot(grid[r, :] if c is None else grid[r, c],
                             sharex=axes[0] if axes else None)
        axes.append(ax)
        return ax

    top = []
    for c, name in enumerate(("p1", "p2")):
        ax = add(0, c)
        top.append(ax)
        est = (det.estimates or {}).get(f"{name}_hat_pa")
        ax.plot(t[sl], getattr(batch, f"{name}_pa")[i][sl] * MPA, label="measured", **MEASURED)
        if est is not None:
            ax.plot(t[sl], np.asarray(est[i])[sl] * MPA, label="estimated", **ESTIMATED)
        ax.set_ylabel(f"chamber {c + 1}: {name} (MPa)")
    r = 1
    if pressure_residual:
        for c in range(2):
            ax = add(r, c)
            e = det.residual[i, :, c] * KPA
            ax.plot(t[sl], e[sl], lw=0.5, color="C0",
                    label="residual e = measured - estimated")
            _limits(ax, e[t >= r0])
            ax.set_ylabel(f"e{c + 1} (kPa)")
        r += 1
    ylabel = f"{view.name} ({view.unit})"
    panels = [(add(r), view.panels[0])] if wide else [(add(r, c), ch)
                                                      for c, ch in enumerate(view.panels)]
    for ax, channels in panels:
        levels = [_channel_level(stat, c, det.threshold, view.relative, ref_mask)
                  for c, _ in channels]
        drawn = _statistic_panel(ax, t, sl, stat, channels, levels, runs, ylabel, view.scale)
        cols = [c for c, _ in channels if c < stat.shape[1]]
        _limits(ax, stat[monitored][:, cols] * view.scale, drawn)
    if not wide and view.alarm is not None:
        ax = add(r + 1)
        c, label = view.alarm
        level = _channel_level(stat, c, det.threshold, False, ref_mask)
        drawn = _statistic_panel(ax, t, sl, stat, [(c, label)], [level], runs,
                                 f"alarm statistic ({view.alarm_unit})", 1.0)
        _limits(ax, stat[monitored, c], drawn)
    bottom = axes[-1:] if (wide or view.alarm is not None) else axes[-2:]
    for ax in axes:
        if np.isfinite(t_mon):
            ax.axvspan(t[0], t_mon, color="0.5", alpha=0.08, lw=0,
                       label="not monitored (warm-up, reference)" if ax is axes[0] else None)
        if ax not in bottom:
            ax.tick_params(labelbottom=False)
    for ax in bottom:
        ax.set_xlabel("t (s)")
    _mark_onset(axes, _num(row.get("onset_s")), top)
    bad = getattr(det, "bad_sample", None)
    if bad is not None and bad[i].any():
        for ax in top:
            ax.plot(t[bad[i]], np.full(int(bad[i].sum()), ax.get_ylim()[0]), "x", color="C4",
                    ms=5, label="bad sample (skipped)", zorder=4)
    right = {ax for ax in axes if ax.get_subplotspec().colspan.start == 1}
    for ax in axes:
        # few ticks and legends: each costs lines and texts to draw, and two figures must
        # render fast; a right-hand (chamber 2) panel repeats its left neighbour's entries
        ax.locator_params(axis="y", nbins=4)
        if ax not in right:
            _legend_above(ax)
    ax.locator_params(axis="x", nbins=8)
    ax.set_xlim(t[0], t[-1])
    fig.suptitle(title, y=1.0 - 0.12 / height, va="top")
    return fig


def timeline_figure(plt, t, det, i: int, title: str, method: str, rule: str | None,
                    decision: dict, metrics_cfg: dict):
    """An unlabelled recording's alarm timeline: the statistic of every channel with its alarm
    level and the counted runs (as `trial_figure`), then the isolated kind per sample."""
    stat = np.asarray(det.statistic[i], dtype=np.float64)
    view = statistic_view(rule, method, stat.shape[1])
    _, r0, r1, t_mon = decision_windows(decision) if decision else (0.0, t[0], t[0], t[0])
    ref_mask = (t >= r0) & (t < r1)
    runs = counted_run_mask(det.alarm[i], t, float(metrics_cfg.get("hold_s", 0.0)), t_mon)
    sl = _decimate(t.size)
    fig = plt.figure(figsize=(11.5, 5.6))
    grid = fig.add_gridspec(2, 1, left=0.08, right=0.985, bottom=0.09, top=0.86, hspace=0.35,
                            height_ratios=[2.0, 1.0])
    ax = fig.add_subplot(grid[0])
    channels = [ch for panel in view.panels for ch in panel]
    levels = [_channel_level(stat, c, det.threshold, view.relative, ref_mask) for c, _ in channels]
    drawn = _statistic_panel(ax, t, sl, stat, channels, levels, runs,
                             f"{view.name} ({view.unit})", view.scale)
    monitored = t >= t_mon
    _limits(ax, stat[monitored][:, [c for c, _ in channels if c < stat.shape[1]]] * view.scale,
            drawn)
    ax2 = fig.add_subplot(grid[1], sharex=ax)
    ax2.plot(t[sl], det.isolated[i][sl], drawstyle="steps-post", lw=1.0, color="C0",
             label="isolated kind")
    _shade(ax2, t[sl], runs[sl], label="counted alarm run")
    ax2.set_yticks(range(-1, len(KINDS)), ["-"] + list(KINDS))
    ax2.set_xlabel("t (s)")
    for a in (ax, ax2):
        if np.isfinite(t_mon):
            a.axvspan(t[0], t_mon, color="0.5", alpha=0.08, lw=0,
                      label="not monitored (warm-up, reference)" if a is ax else None)
        _legend_above(a, ncol=3)
    ax.tick_params(labelbottom=False)
    ax.set_xlim(t[0], t[-1])
    fig.suptitle(title, y=0.985, va="top")
    return fig


def shown_trials(trials, max_trials: int = 1) -> list[int]:
    """The rows of ``trials`` (a batch's trial table) that `paper_style` draws: the first
    ``max_trials`` faulty ones, then the first ``max_trials`` healthy ones."""
    faulty = (trials["fault_kind"] != "none").to_numpy()
    return [int(i) for want in (True, False) for i in np.flatnonzero(faulty == want)[:max_trials]]


def paper_style(batch, det, out_dir: Path, rule: dict, metrics_cfg: dict, max_trials: int = 1,
                rows=None) -> list:
    """One PNG per shown trial (the first faulty and the first healthy trial) into
    ``out_dir``; ``rows`` are the job's `trials.csv` rows (method, decision and outcome of each
    trial; without them the title names the fault only). The grey band is the time before
    monitoring starts (warm-up and reference window)."""
    plt = pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = np.asarray(batch.t_s, dtype=np.float64)
    tr = batch.trials
    written = []
    for i in shown_trials(tr, max_trials):
        row = dict(tr.iloc[i])
        if rows is not None:
            row.update({k: v for k, v in dict(rows.iloc[i]).items()})
        method = str(row.get("method", "detector"))
        decision = row.get("decision")
        fig = trial_figure(plt, t, batch, det, i, row, method, decision, rule, metrics_cfg)
        path = out_dir / f"trial_{tr['fault_kind'].iloc[i]}_{tr['index'].iloc[i]}.png"
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        written.append(path)
    return written
