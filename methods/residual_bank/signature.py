"""The residual bank's structure: which MSO sets it uses, their fault signature matrix, and the
isolation of a fired pattern against it (`isolate`, one numba function per alarmed sample).

The MSO sets are those of the actuator's structural model (`datasets.structure_model`, the
load force an unknown input), named by their equations; four of the seven are used, chosen so
that every residual decouples a different fault:

    r1  MSO {e_spool_x, e_spool_v, e_q1, e_ps, e_p1, e_qi, e_x, y_x, y_p1, d_*}: chamber 1's
        flow balance; decouples external_2 and bias_p2
    r2  the same for chamber 2; decouples external_1 and bias_p1
    r6  MSO without e_qi: the two balances with the internal flow eliminated, r1 + r2 (the ram
        velocity cancels too); decouples the internal leak
    r7  MSO without e_ps: the balance of the chamber the supply does not feed (r2 while the
        spool extends, r1 while it retracts); decouples supply_drop

The other three add no isolability a practical residual can deliver: MSO 3 and MSO 4 are
sensitive to every fault, and MSO 5 (decoupling bias_x) differs from r6 only in taking the
chamber volumes from an integrated velocity instead of the measured position, which a 0.5 mm
offset changes by 0.2 %.

`FSM` is the toolbox's fault signature matrix of these four MSO sets (`model.FSM`; a test
recomputes it), rows r1, r2, r6, r7, columns the label codes 1-7 (`datasets.faults.CODES`).
Structurally a position bias enters every one of them (through the chamber volumes), so its
column is all ones; in practice a constant 0.5 mm offset barely shows (see the detector's doc).
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["RESIDUALS", "MSO_EQUATIONS", "FAULT_CODES", "FSM", "isolate"]

RESIDUALS = ("r1", "r2", "r6", "r7")
_DIFF = ("d_xsp", "d_vsp", "d_p1", "d_p2", "d_x")
MSO_EQUATIONS = {
    "r1": ("e_spool_x", "e_spool_v", "e_q1", "e_ps", "e_p1", "e_qi", "e_x", "y_x", "y_p1",
           "d_xsp", "d_vsp", "d_p1", "d_x"),
    "r2": ("e_spool_x", "e_spool_v", "e_q2", "e_ps", "e_p2", "e_qi", "e_x", "y_x", "y_p2",
           "d_xsp", "d_vsp", "d_p2", "d_x"),
    "r6": ("e_spool_x", "e_spool_v", "e_q1", "e_q2", "e_ps", "e_p1", "e_p2", "e_x", "y_x",
           "y_p1", "y_p2") + _DIFF,
    "r7": ("e_spool_x", "e_spool_v", "e_q1", "e_q2", "e_p1", "e_p2", "e_qi", "e_x", "y_x",
           "y_p1", "y_p2") + _DIFF,
}
# external_1, external_2, internal, bias_p1, bias_p2, bias_x, supply_drop
FAULT_CODES = (1, 2, 3, 4, 5, 6, 7)
FSM = np.array([
    [1, 0, 1, 1, 0, 1, 1],   # r1
    [0, 1, 1, 0, 1, 1, 1],   # r2
    [1, 1, 0, 1, 1, 1, 1],   # r6
    [1, 1, 1, 1, 1, 1, 0],   # r7
], dtype=np.int64)


@njit(cache=True)
def isolate(stat, raw, lam_c, lam_z, rel, d1, d2, fsm):
    """The label code (1-7) of the test's levels ``stat`` (at least 8: the plain channels of
    r1, r2, r6, r7, then their sign-weighted ones; level = |change of the mean| / lam_c, less
    the test's envelope if it has one) and ``raw`` (the same without the envelope).
    Residual i's level is max(stat[i], stat[i + 4]) and its change D_i (L/min) the larger of
    those two channels' |change|; it fired if its level exceeds ``lam_z`` and D_i exceeds
    ``rel`` times the largest D_j (a decoupled residual is decoupled only to the model's
    accuracy). ``d1``, ``d2`` are the signed changes of r1's and r2's means (L/min), ``fsm``
    the (4, 7) signature matrix.

    1. the column nearest the pattern: fewest residuals that disagree (fired where the column
       has 0, or quiet where it has 1);
    2. ties: the column whose decoupled residuals (its zeros) are quietest (lowest largest
       raw level among them: inside an envelope a residual still carries its change); then
       the lower code;
    3. the structurally non-isolable pairs by the faults' form: a leak only removes fluid, so
       its chamber's unexplained outflow rises (d > 0), while a transducer reading high makes
       the predicted valve flow smaller on both strokes (d < 0): external_1 if d1 > 0 else
       bias_p1, external_2 if d2 > 0 else bias_p2.
    """
    n_res = fsm.shape[0]
    top = 0.0
    for j in range(n_res):
        top = max(top, stat[j] * lam_c[j], stat[j + n_res] * lam_c[j + n_res])
    best = 0
    best_ham = 1 << 30
    best_inc = np.inf
    for f in range(fsm.shape[1]):
        ham = 0
        inc = 0.0
        for j in range(n_res):
            level = max(stat[j], stat[j + n_res])
            change = max(stat[j] * lam_c[j], stat[j + n_res] * lam_c[j + n_res])
            fired = 1 if (level > lam_z and change > rel * top) else 0
            if fsm[j, f] != fired:
                ham += 1
            quiet = max(raw[j], raw[j + n_res])
            if fsm[j, f] == 0 and quiet > inc:
                inc = quiet
        if ham < best_ham or (ham == best_ham and inc < best_inc):
            best, best_ham, best_inc = f, ham, inc
    code = best + 1
    if code == 1 or code == 4:
        return 1 if d1 > 0.0 else 4
    if code == 2 or code == 5:
        return 2 if d2 > 0.0 else 5
    return code
