"""The structural analysis as Markdown and as figures (`benchmark.structure_analysis`).

`render_markdown(result)` writes the tables; `plot_isolability` draws the isolability matrices
with the three sensors and with the proposed sensors added, `plot_detectability` the model's
Dulmage-Mendelsohn decomposition with its fault equations (a fault is detectable when its
equation lies in the overdetermined part) beside the fault signature matrix of the MSO sets.
Both plots use the toolbox's own drawing (`IsolabilityAnalysis(ax=...)`, `PlotDM`).
"""
from __future__ import annotations

import numpy as np

__all__ = ["DEFAULT_HEAD", "render_markdown", "plot_isolability", "plot_detectability"]

DEFAULT_HEAD = """# Structural analysis: which faults three sensors can tell apart

The actuator model (`datasets/structure_model.py`) analysed with `faultdiagnosistoolbox`: the
three sensors x, p1, p2, the valve input u known, the load force unknown.

"""

_CAUSALITY = {"mixed": "mixed (integrate and differentiate)", "der": "derivative only",
              "int": "integral only"}


def _matrix_table(im, faults) -> list[str]:
    # "x": the row's fault cannot be isolated from the column's
    lines = ["| cannot be isolated from | " + " | ".join(f"`{f}`" for f in faults) + " |",
             "|---|" + "---|" * len(faults)]
    for i, f in enumerate(faults):
        cells = ["x" if im[i][j] else "." for j in range(len(faults))]
        lines.append(f"| `{f}` | " + " | ".join(cells) + " |")
    return lines


def _pairs(pairs, none: str = "none") -> str:
    return ", ".join(f"{a} / {b}" for a, b in pairs) if pairs else none


def _sets(placement) -> str:
    sets = [s["sensors"] for s in placement["sets"]]
    if sets == [[]]:
        return "no added sensor improves isolability"
    return "; ".join("{" + ", ".join(s) + "}" for s in sets)


def render_markdown(result: dict) -> str:
    """The analysis as Markdown: model size, detectability, isolability, MSO sets, sensor
    placement (every table the task prints)."""
    faults = result["faults"]
    L = [f"Model: {result['n_equations']} equations (relations and differential constraints) in "
         f"{result['n_unknowns']} unknowns, redundancy {result['redundancy']}; known "
         f"{', '.join(result['inputs'] + result['sensors'])}; unknown input "
         f"`{result['unknown_input']}`.", ""]

    L += ["## Detectability", "",
          "| fault | " + " | ".join(_CAUSALITY[c] for c in result["detectability"]) + " |",
          "|---|" + "---|" * len(result["detectability"])]
    for f in faults:
        L.append(f"| `{f}` | " + " | ".join(
            "yes" if f in d["detectable"] else "**no**" for d in result["detectability"].values())
            + " |")

    im = result["isolability"]["mixed"]
    L += ["", "## Isolability with the three sensors (mixed causality)", "",
          "`x`: the row's fault cannot be isolated from the column's (the toolbox's isolability "
          "matrix); `.`: it can.", "", *_matrix_table(im, faults), "",
          f"Symmetric: {'yes' if np.array_equal(im, np.transpose(im)) else 'no'}. "
          f"Pairs that cannot be told apart: {_pairs(result['non_isolable_pairs']['mixed'])}.",
          "", "Under the other causality assumptions (pairs of which at least one fault cannot "
          "be isolated from the other):", ""]
    for c in ("der", "int"):
        if not result["detectability"][c]["detectable"]:
            L.append(f"- {_CAUSALITY[c]}: no fault is detectable")
        else:
            L.append(f"- {_CAUSALITY[c]}: {_pairs(result['non_isolable_pairs'][c])}")
    same = result["mso_isolability"] == im
    L += ["", f"## MSO sets: {len(result['msos'])}", "",
          "Each MSO set is the support of one residual; it responds to the faults of its "
          "equations and is decoupled from the others. One residual per MSO set gives "
          + ("the same isolability as above." if same else "a weaker isolability than above."),
          "", "| MSO | equations | faults | decoupled |", "|---|---|---|---|"]
    for k, m in enumerate(result["msos"]):
        L.append(f"| {k + 1} | {', '.join(m['equations'])} | {', '.join(m['faults'])} | "
                 f"{', '.join(m['decoupled']) or '-'} |")

    L += ["", "## Sensor placement (`SensorPlacementIsolability`)", "",
          "Candidates: " + "; ".join(f"`{k}` {v}" for k, v in result["sensor_candidates"].items())
          + ".", ""]
    for p in result["sensor_placement"]:
        tag = "faulty (each with a fault of its own)" if p["new_sensors_faulty"] else "fault-free"
        ident = all(s["identity"] for s in p["sets"])
        L.append(f"- new sensors {tag}: minimal sets {_sets(p)}; with it added every fault is "
                 f"isolable: {'yes' if ident else 'no'}")
    L.append(f"- candidates without the load cell: {_sets(result['sensor_placement_without_load_cell'])}")
    L += ["", "Each candidate on its own (pairs that stay non-isolable, MSO sets):", "",
          "| added sensor | pairs not isolable | MSO sets |", "|---|---|---|"]
    for c, s in result["single_sensor"].items():
        L.append(f"| `{c}` | {_pairs(s['non_isolable_pairs'])} | {s['n_msos']} |")

    load = result["unknown_input"]
    L += ["", "## Within one operating mode", "",
          "The tables above take every branch of the piecewise relations at once (a whole "
          "cycle). At any instant the spool's sign picks the metering edges (extend, "
          "x_sp >= 0: the supply feeds chamber 1 and chamber 2 drains; retract: the reverse) "
          "and the ram slips or is held (then the friction force is whatever balances it).", "",
          f"| valve | ram | pairs not isolable | sensor placement | + `ps` | + `{load}` | "
          f"+ `ps`, `{load}` |", "|---|---|---|---|---|---|---|"]
    for m in result["modes"]:
        place = ("- (underdetermined)" if m["placement"] is None
                 else "; ".join("{" + ", ".join(s) + "}" for s in m["placement"]))
        ws = m["with_sensors"]
        L.append(f"| {m['valve']} | {m['friction']} | {_pairs(m['non_isolable_pairs'])} | "
                 f"{place} | {_pairs(ws['ps'])} | {_pairs(ws[load])} | "
                 f"{_pairs(ws['ps+' + load])} |")

    L += ["", "## The relations", "", "```"]
    width = max(len(n) for n in result["equations"])
    L += [f"{n.ljust(width)}  {t}" for n, t in result["equations"].items()]
    L += ["```", ""]
    return "\n".join(L)


def _style(ax, title: str) -> None:
    ax.set_title(title, fontsize=11)
    ax.tick_params(labelsize=10)
    for lab in ax.get_xticklabels():
        lab.set_rotation(40)
        lab.set_horizontalalignment("right")
    ax.set_xlabel("from fault", fontsize=10)
    ax.set_ylabel("fault", fontsize=10)


def plot_isolability(model, added, added_label: str, path) -> None:
    """Two panels: the isolability matrix of `model` (three sensors) and of `added` (with the
    proposed sensors), a dot where the row's fault cannot be isolated from the column's, faults
    in label order; PNG at 100 dpi."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10.0, 5.0))
    model.IsolabilityAnalysis(ax=axes[0], permute=False)
    _style(axes[0], "x, p1, p2 measured, load unknown")
    added.IsolabilityAnalysis(ax=axes[1], permute=False)
    _style(axes[1], f"with {added_label} added")
    for ax, m in zip(axes, (model, added)):
        im = np.asarray(m.IsolabilityAnalysis())
        # the pairs that cannot be told apart, in red over the toolbox's blue dots
        rows, cols = np.nonzero(im * (1 - np.eye(len(im), dtype=int)))
        ax.plot(cols, rows, "o", color="tab:red", markersize=9)
        n = len(im)
        ax.set_xticks(np.arange(n + 1) - 0.5, minor=True)
        ax.set_yticks(np.arange(n + 1) - 0.5, minor=True)
        ax.grid(which="minor", color="0.85", linewidth=0.8)
        ax.tick_params(which="minor", length=0)
    fig.suptitle("Structural isolability (dot: the row's fault cannot be isolated from the "
                 "column's; red: a pair that cannot be told apart)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_detectability(model, result: dict, path) -> None:
    """The model's Dulmage-Mendelsohn decomposition with its fault equations (the toolbox's
    `PlotDM(eqclass=True, fault=True)`) and the fault signature matrix of the MSO sets; PNG at
    100 dpi."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(15.0, 7.0), gridspec_kw={"width_ratios": [1.5, 1]})
    model.PlotDM(ax=axes[0], eqclass=True, fault=True, verbose=True)
    axes[0].set_title("Dulmage-Mendelsohn decomposition; fault equations in red\n"
                      "(a fault in the overdetermined part, lower right, is detectable)",
                      fontsize=11)
    axes[0].tick_params(labelsize=9)
    fsm = np.asarray(result["fsm"])
    faults = result["faults"]
    ax = axes[1]
    ax.spy(fsm, markersize=9, marker="o")
    ax.set_xticks(np.arange(len(faults)))
    ax.set_xticklabels(faults, rotation=40, ha="right", fontsize=10)
    ax.set_yticks(np.arange(fsm.shape[0]))
    ax.set_yticklabels([f"MSO {k + 1}" for k in range(fsm.shape[0])], fontsize=10)
    ax.xaxis.tick_bottom()
    ax.set_title("Fault signature matrix of the MSO sets\n(dot: the residual responds to the "
                 "fault)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
