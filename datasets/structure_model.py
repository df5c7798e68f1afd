"""The actuator as a `faultdiagnosistoolbox.DiagnosisModel`: the truth model's equations for
structural fault analysis (detectability, isolability, MSO sets, sensor placement).

The equations are those of the truth model (`docs/model.md`, section 3) written as the
toolbox's symbolic model: a list of relations that are zero, each unknown first derivative a
variable of its own tied to its variable by a differential constraint (`DiffConstraint`), and
every fault a variable that appears in exactly one relation and is zero when healthy. The
load force is an unknown input: it has no equation of its own, so no residual may assume it.

Unknown variables (`MODEL_DEF["x"]`)

    xsp, vsp     spool position (m) and velocity (m/s); dxsp, dvsp their derivatives
    q1           valve flow into chamber 1 (m^3/s)
    q2           valve flow out of chamber 2 into the valve (m^3/s)
    ps           supply pressure (Pa)
    p1, p2       chamber pressures (Pa); dp1, dp2 their derivatives (Pa/s)
    q_i          internal (cross-port) leak flow from chamber 1 into chamber 2 (m^3/s)
    x, v         ram position (m) and velocity (m/s); dx, dv their derivatives
    F_fric       friction force on the ram, against the motion (N)
    F_load       load force on the ram, positive in +x (N): the unknown input

Known variables (`MODEL_DEF["z"]`)

    u            valve input voltage (V), known as applied
    y_x          measured ram position (m)
    y_p1, y_p2   measured chamber pressures (Pa)

Faults (`MODEL_DEF["f"]`, in the benchmark's label order 1-7), each zero when healthy

    external_1   leak flow from chamber 1 to tank (m^3/s); the truth model's laminar law is
                 k_el1 (p1 - p_e), its orifice law k_el1 sqrt(dp_nom) ssqrt(p1 - p_e)
    external_2   leak flow from chamber 2 to tank (m^3/s), likewise with p2 - p_e
    internal     cross-port leak flow from chamber 1 into chamber 2 (m^3/s), likewise with p1 - p2
    bias_p1      offset of the chamber 1 pressure transducer (Pa)
    bias_p2      offset of the chamber 2 pressure transducer (Pa)
    bias_x       offset of the position measurement (m)
    supply_drop  relative drop of the supply pressure (-): p_s = p_s0 (1 - supply_drop)

Each leak enters as an additive flow: a structural fault is an arbitrary signal, so a leak
coefficient times its pressure drop and the flow itself have the same structure; the flow
form keeps the leak's pressure drop out of the structure, where it would otherwise make a
pressure transducer's bias look as if it entered a chamber through the leak law. The internal
leak flows out of one chamber and into the other, so it is the unknown `q_i` with its own
relation, `q_i = internal`.

Relations (`MODEL_DEF["rels"]`, the names of `EQUATIONS` in order), with
ssqrt(y) = sign(y) sqrt(|y|) and K_v = C_d w sqrt(2/rho):

    e_spool_x   dxsp = vsp                                                     (m/s)
    e_spool_v   dvsp = omega_n^2 (k_sp u - xsp) - 2 d_m omega_n vsp            (m/s^2)
    e_q1        q1 = K_v xsp ssqrt(ps - p1)  if xsp >= 0,  K_v xsp ssqrt(p1 - p_e)  else  (m^3/s)
    e_q2        q2 = K_v xsp ssqrt(p2 - p_e) if xsp >= 0,  K_v xsp ssqrt(ps - p2)   else  (m^3/s)
    e_ps        ps = p_s0 (1 - supply_drop)                                    (Pa)
    e_p1        dp1 = beta / (V1_0 + A (x - x_min)) (q1 - A v - external_1 - q_i)   (Pa/s)
    e_p2        dp2 = beta / (V2_0 + A (x_max - x)) (A v - q2 - external_2 + q_i)   (Pa/s)
    e_qi        q_i = internal                                                 (m^3/s)
    e_x         dx = v                                                         (m/s)
    e_ram       m dv = A (p1 - p2) + F_load - F_fric                           (N)
    e_fric      F_fric = f_a                       if v = 0 and |f_a| < f_st (stuck),
                         f_st sign(f_a)            if v = 0 (break-away),
                         (f_sl + (f_st - f_sl) exp(-|v|/a)) sign(v) + d v  else (slipping),
                with f_a = A (p1 - p2) + F_load                                (N)
    y_x         y_x = x + bias_x                                               (m)
    y_p1        y_p1 = p1 + bias_p1                                            (Pa)
    y_p2        y_p2 = p2 + bias_p2                                            (Pa)
    d_xsp, d_vsp, d_p1, d_p2, d_x, d_v   the differential constraints d/dt xsp = dxsp, ...

Parameters (`MODEL_DEF["parameters"]`, `parameter_values` gives them from a `PlantParams`):
A (m^2), m (kg), x_min, x_max (m), d (N s/m), f_sl, f_st (N), a (m/s), k_sp (m/V), omega_n
(rad/s), d_m (-), V1_0, V2_0 (m^3), p_s0, p_e (Pa), beta (Pa), K_v (m^3/(s m Pa^0.5)).

Operating modes. The toolbox reads which variables each relation holds, so a piecewise
relation counts with every branch at once: the structure of a whole cycle, in which the spool
takes both signs and the ram both slips and sticks. `build_model(valve, friction)` keeps one
branch: `valve="extend"` (x_sp >= 0: q1 from the supply, q2 to tank) or `"retract"` (the
reverse), so p_s enters one valve flow only; `friction="slipping"` (the Stribeck law in v) or
`"stuck"`, where the relation e_fric becomes v = 0 and the friction force is whatever balances
the ram (it then appears in e_ram alone, with the load). The end stops are left out: in
contact the ram is held, which the stuck mode covers.
"""
from __future__ import annotations

import faultdiagnosistoolbox as fdt
import sympy as sym

__all__ = ["FAULTS", "SENSORS", "INPUTS", "UNKNOWNS", "LOAD", "SENSOR_CANDIDATES", "EQUATIONS",
           "VALVE_MODES", "FRICTION_MODES", "PARAMETERS", "MODEL_DEF", "build_model",
           "parameter_values", "ssqrt"]

FAULTS = ("external_1", "external_2", "internal", "bias_p1", "bias_p2", "bias_x", "supply_drop")
SENSORS = ("y_x", "y_p1", "y_p2")
INPUTS = ("u",)
UNKNOWNS = ("xsp", "vsp", "dxsp", "dvsp", "q1", "q2", "ps", "p1", "p2", "dp1", "dp2", "q_i",
            "x", "v", "dx", "dv", "F_fric", "F_load")
LOAD = "F_load"
# sensors that could be added, by the unknown each measures: supply pressure, load cell, ram
# velocity, spool position
SENSOR_CANDIDATES = {"ps": "supply pressure p_s (Pa)", "F_load": "load force cell F (N)",
                     "v": "ram velocity v (m/s)", "xsp": "spool position x_sp (m)"}
# operating modes: the spool's sign picks the valve's metering edges (extend: supply to
# chamber 1, chamber 2 to tank; retract: the reverse), and the ram slips or is held
VALVE_MODES = ("extend", "retract")
FRICTION_MODES = ("slipping", "stuck")
PARAMETERS = ("A", "m", "x_min", "x_max", "d", "f_sl", "f_st", "a", "k_sp", "omega_n", "d_m",
              "V1_0", "V2_0", "p_s0", "p_e", "beta", "K_v")

_S = {n: sym.Symbol(n, real=True) for n in UNKNOWNS + FAULTS + SENSORS + INPUTS + PARAMETERS}
ssqrt = sym.Function("ssqrt")  # signed square root, sign(y) sqrt(|y|)


def _relations(valve: str | None = None, friction: str | None = None) -> dict:
    s = _S
    xsp, vsp, dxsp, dvsp = s["xsp"], s["vsp"], s["dxsp"], s["dvsp"]
    q1, q2, ps, p1, p2, dp1, dp2, q_i = (s[k] for k in ("q1", "q2", "ps", "p1", "p2", "dp1",
                                                          "dp2", "q_i"))
    x, v, dx, dv, F_fric, F_load = (s[k] for k in ("x", "v", "dx", "dv", "F_fric", "F_load"))
    A, m, x_min, x_max, d, f_sl, f_st, a = (s[k] for k in ("A", "m", "x_min", "x_max", "d",
                                                            "f_sl", "f_st", "a"))
    k_sp, wn, d_m, V1_0, V2_0, p_s0, p_e, beta, K_v = (
        s[k] for k in ("k_sp", "omega_n", "d_m", "V1_0", "V2_0", "p_s0", "p_e", "beta", "K_v"))
    f_a = A * (p1 - p2) + F_load
    slipping = (f_sl + (f_st - f_sl) * sym.exp(-sym.Abs(v) / a)) * sym.sign(v) + d * v
    q1_ext, q1_ret = K_v * xsp * ssqrt(ps - p1), K_v * xsp * ssqrt(p1 - p_e)
    q2_ext, q2_ret = K_v * xsp * ssqrt(p2 - p_e), K_v * xsp * ssqrt(ps - p2)
    q1_rhs, q2_rhs = {
        None: (sym.Piecewise((q1_ext, xsp >= 0), (q1_ret, True)),
               sym.Piecewise((q2_ext, xsp >= 0), (q2_ret, True))),
        "extend": (q1_ext, q2_ext), "retract": (q1_ret, q2_ret)}[valve]
    fric = {
        None: -F_fric + sym.Piecewise((f_a, sym.Eq(v, 0) & (sym.Abs(f_a) < f_st)),
                                      (f_st * sym.sign(f_a), sym.Eq(v, 0)),
                                      (slipping, True)),
        "slipping": -F_fric + slipping,
        # held: the friction force is whatever balances the ram, so the relation is v = 0
        "stuck": -v}[friction]
    return {
        "e_spool_x": -dxsp + vsp,
        "e_spool_v": -dvsp + wn**2 * (k_sp * s["u"] - xsp) - 2 * d_m * wn * vsp,
        "e_q1": -q1 + q1_rhs,
        "e_q2": -q2 + q2_rhs,
        "e_ps": -ps + p_s0 * (1 - s["supply_drop"]),
        "e_p1": -dp1 + beta / (V1_0 + A * (x - x_min)) * (q1 - A * v - s["external_1"] - q_i),
        "e_p2": -dp2 + beta / (V2_0 + A * (x_max - x)) * (A * v - q2 - s["external_2"] + q_i),
        "e_qi": -q_i + s["internal"],
        "e_x": -dx + v,
        "e_ram": -m * dv + A * (p1 - p2) + F_load - F_fric,
        "e_fric": fric,
        "y_x": -s["y_x"] + x + s["bias_x"],
        "y_p1": -s["y_p1"] + p1 + s["bias_p1"],
        "y_p2": -s["y_p2"] + p2 + s["bias_p2"],
        "d_xsp": fdt.DiffConstraint("dxsp", "xsp"),
        "d_vsp": fdt.DiffConstraint("dvsp", "vsp"),
        "d_p1": fdt.DiffConstraint("dp1", "p1"),
        "d_p2": fdt.DiffConstraint("dp2", "p2"),
        "d_x": fdt.DiffConstraint("dx", "x"),
        "d_v": fdt.DiffConstraint("dv", "v"),
    }


_RELS = _relations()
EQUATIONS = tuple(_RELS)  # the name of each relation, in the model's row order
MODEL_DEF = {"type": "Symbolic", "x": list(UNKNOWNS), "f": list(FAULTS),
             "z": list(INPUTS + SENSORS), "parameters": list(PARAMETERS),
             "rels": list(_RELS.values())}


def build_model(valve: str | None = None, friction: str | None = None,
                name: str = "Servovalve-driven double-rod actuator") -> fdt.DiagnosisModel:
    """A fresh `DiagnosisModel` of the actuator with the three sensors x, p1, p2 and the load
    force unknown; the possible locations of an added sensor are `SENSOR_CANDIDATES`.

    `valve` and `friction` pick one operating mode (`VALVE_MODES`, `FRICTION_MODES`); None
    keeps every branch of the piecewise relations, the structure of a whole cycle."""
    if valve not in (None, *VALVE_MODES):
        raise ValueError(f"valve={valve!r}: one of {', '.join(VALVE_MODES)} or None")
    if friction not in (None, *FRICTION_MODES):
        raise ValueError(f"friction={friction!r}: one of {', '.join(FRICTION_MODES)} or None")
    rels = MODEL_DEF["rels"] if valve is None and friction is None else \
        list(_relations(valve, friction).values())
    model = fdt.DiagnosisModel({**MODEL_DEF, "rels": rels}, name=name)
    model.e = list(EQUATIONS)  # the toolbox's plots and listings then name each relation
    model.PossibleSensorLocations(list(SENSOR_CANDIDATES))
    return model


def parameter_values(plant) -> dict:
    """The model's parameters (name -> SI value) from a `datasets.plant.PlantParams`."""
    return {"A": plant.area_m2, "m": plant.mass_kg, "x_min": plant.x_min_m,
            "x_max": plant.x_max_m, "d": plant.viscous_nspm, "f_sl": plant.f_slip_n,
            "f_st": plant.f_stick_n, "a": plant.stribeck_mps, "k_sp": plant.valve_gain_mpv,
            "omega_n": plant.wn_radps, "d_m": plant.damping, "V1_0": plant.v1_0_m3,
            "V2_0": plant.v2_0_m3, "p_s0": plant.ps_pa, "p_e": plant.pe_pa,
            "beta": plant.beta_pa, "K_v": plant.valve_coeff}
