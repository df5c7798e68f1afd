"""Structural fault analysis of the actuator model with `faultdiagnosistoolbox`.

`analyse()` runs the toolbox on `datasets.structure_model` and returns plain data (lists,
dicts, strings: JSON as it stands):

- detectability and single-fault isolability with the three sensors x, p1, p2 and the load
  force unknown, under the toolbox's three causality assumptions: `mixed` (its default: a
  residual generator may integrate and differentiate), `der` (differentiate only) and `int`
  (integrate only);
- the MSO sets (minimal structurally overdetermined sets of equations, each the support of one
  residual) and their fault signature matrix (FSM: which faults each residual is sensitive to),
  and the isolability that a residual per MSO set gives;
- `SensorPlacementIsolability`: the minimal sets of added sensors among the candidates
  (`SENSOR_CANDIDATES`: supply pressure, load cell, velocity, spool position) that make every
  fault isolable from every other, with the new sensors fault-free and with them faulty, and the
  isolability matrix with each proposed set added;
- for each candidate on its own, the fault pairs that stay non-isolable with it added;
- the same within one operating mode (`MODES`): the piecewise relations hold every branch at
  once, the structure of a whole cycle, while at any instant the spool's sign picks one pair of
  metering edges (the supply feeds one chamber only) and the ram either slips or is held.

An isolability matrix `im` is over the faults in `FAULTS` order: `im[i][j] = 1` when fault i
cannot be isolated from fault j (the toolbox's convention), so the identity is full
isolability. The analysis is structural: a fault is an arbitrary signal, so a pair that is not
structurally isolable has no residual, built from the model's equations alone, that responds
to one and not to the other.
"""
from __future__ import annotations

import itertools
import time

import numpy as np

__all__ = ["CAUSALITIES", "MODES", "analyse", "isolability", "non_isolable_pairs",
           "with_sensors"]

CAUSALITIES = ("mixed", "der", "int")
# (valve, friction) modes of `datasets.structure_model.build_model`
MODES = (("extend", "slipping"), ("retract", "slipping"), ("extend", "stuck"),
         ("retract", "stuck"))


def _faults(model) -> list[str]:
    return [str(f) for f in model.f]


def isolability(model, causality: str = "mixed") -> list[list[int]]:
    """The toolbox's structural single-fault isolability matrix of `model` as nested lists:
    entry [i][j] = 1 when fault i cannot be isolated from fault j."""
    return np.asarray(model.IsolabilityAnalysis(causality=causality), dtype=int).tolist()


def non_isolable_pairs(im, faults) -> list[list[str]]:
    """The pairs {fi, fj}, i < j, of which at least one cannot be isolated from the other."""
    im = np.asarray(im)
    return [[faults[i], faults[j]] for i, j in itertools.combinations(range(len(faults)), 2)
            if im[i, j] or im[j, i]]


def with_sensors(model, sensors, faulty: bool = False):
    """A copy of `model` with a sensor added on each unknown in `sensors` (named z<unknown>);
    with `faulty`, each new sensor has a fault of its own (f z<unknown>)."""
    m = model.copy()
    m.SensorLocationsWithFaults(list(sensors) if faulty else None)
    if sensors:
        m.AddSensors(list(sensors))
    return m


def _equation_text(model, names) -> dict:
    # a relation's text as the toolbox holds it (`0 = expr` for a relation, "d/dt ..." for a
    # differential constraint)
    out = {}
    for name, rel in zip(names, model.syme):
        if isinstance(rel, list):
            out[name] = f"d/dt {rel[1]} = {rel[0]}"
        else:
            out[name] = f"0 = {rel.lhs}"
    return out


def _placement(model, candidates, faulty: bool) -> dict:
    m = model.copy()
    m.PossibleSensorLocations(list(candidates))
    m.SensorLocationsWithFaults(list(candidates) if faulty else None)
    sets, _ = m.SensorPlacementIsolability()
    sets = [sorted(str(s) for s in ss) for ss in sets]
    result = []
    for ss in sets:
        added = with_sensors(model, ss, faulty=faulty)
        im = isolability(added)
        result.append({"sensors": ss, "faults": _faults(added), "isolability": im,
                       "identity": bool(np.array_equal(im, np.eye(len(im), dtype=int)))})
    return {"new_sensors_faulty": faulty, "sets": result}


def _mode(model, valve, friction, faults, load) -> dict:
    out = {"valve": valve, "friction": friction,
           "non_isolable_pairs": non_isolable_pairs(isolability(model), faults),
           "underdetermined": bool(model.IsUnderdetermined())}
    # the toolbox places sensors only in a model without an underdetermined part; a held ram
    # leaves the friction force and the load in one relation
    out["placement"] = None if out["underdetermined"] else \
        [sorted(str(x) for x in ss) for ss in model.SensorPlacementIsolability()[0]]
    out["with_sensors"] = {
        "+".join(ss): non_isolable_pairs(isolability(with_sensors(model, ss)), faults)
        for ss in (["ps"], [load], ["ps", load])}
    return out


def analyse(step=None) -> dict:
    """The structural analysis of the actuator (see the module docstring). `step(name)` is
    called before each part with the part's name (for progress output)."""
    from datasets.structure_model import (EQUATIONS, FAULTS, INPUTS, LOAD, SENSOR_CANDIDATES,
                                          SENSORS, build_model)

    def note(name):
        if step is not None:
            step(name)

    times = {}
    t = time.perf_counter()
    note("model")
    model = build_model()
    faults = _faults(model)
    out = {"model": model.name, "faults": faults, "sensors": list(SENSORS),
           "inputs": list(INPUTS), "unknown_input": LOAD,
           "unknowns": [str(x) for x in model.x], "equations": _equation_text(model, EQUATIONS),
           "n_equations": int(model.ne()), "n_unknowns": int(model.nx()),
           "redundancy": int(model.Redundancy())}
    times["model_s"] = time.perf_counter() - t

    t = time.perf_counter()
    note("detectability and isolability")
    out["detectability"], out["isolability"], out["non_isolable_pairs"] = {}, {}, {}
    for c in CAUSALITIES:
        df, ndf = model.DetectabilityAnalysis(causality=c)
        out["detectability"][c] = {"detectable": [str(f) for f in df],
                                   "not_detectable": [str(f) for f in ndf]}
        im = isolability(model, c)
        out["isolability"][c] = im
        out["non_isolable_pairs"][c] = non_isolable_pairs(im, faults)
    times["isolability_s"] = time.perf_counter() - t

    t = time.perf_counter()
    note("MSO sets")
    msos = [np.sort(s) for s in model.MSO()]
    # the smallest sets first: each is one residual, and the small ones are the cheap ones
    msos.sort(key=lambda s: (len(s), list(s)))
    fsm = np.asarray(model.FSM(msos), dtype=int)
    out["msos"] = [{"equations": [EQUATIONS[i] for i in s],
                    "faults": [faults[j] for j in np.flatnonzero(fsm[k])],
                    "decoupled": [faults[j] for j in np.flatnonzero(fsm[k] == 0)]}
                   for k, s in enumerate(msos)]
    out["fsm"] = fsm.tolist()
    out["mso_isolability"] = np.asarray(model.IsolabilityAnalysisArrs(msos), dtype=int).tolist()
    times["mso_s"] = time.perf_counter() - t

    t = time.perf_counter()
    note("sensor placement")
    out["sensor_candidates"] = dict(SENSOR_CANDIDATES)
    out["sensor_placement"] = [_placement(model, SENSOR_CANDIDATES, faulty=False),
                               _placement(model, SENSOR_CANDIDATES, faulty=True)]
    without_load = [c for c in SENSOR_CANDIDATES if c != LOAD]
    out["sensor_placement_without_load_cell"] = _placement(model, without_load, faulty=False)
    out["single_sensor"] = {}
    for c in SENSOR_CANDIDATES:
        m = with_sensors(model, [c])
        out["single_sensor"][c] = {
            "non_isolable_pairs": non_isolable_pairs(isolability(m), faults),
            "n_msos": len(m.MSO())}
    times["sensor_placement_s"] = time.perf_counter() - t

    t = time.perf_counter()
    note("operating modes")
    out["modes"] = [_mode(build_model(valve, friction), valve, friction, faults, LOAD)
                    for valve, friction in MODES]
    times["modes_s"] = time.perf_counter() - t
    out["timings"] = times
    return out
