"""On-line monitoring: a fitted residual detector's streaming form.

    stream = start(detector)      # any fitted ResidualDetector, with any rule it supports,
                                  # or the leak-augmented EKF (ekf_aug)
    alarm, isolated, statistic = stream.step(t_s, u_v, x_m, p1_pa, p2_pa)

A stream composes two per-sample steps on one constant state:

1. the residual generator's (its class's ``stream_step`` on the state its ``stream_state``
   packs, e.g. `methods.ekf.stream`): the measured sample (SI: s, V, m, Pa, Pa) -> its status
   (`methods.stream_common`) and the chamber residuals e1, e2 (Pa), plus the NIS if the rule
   needs it;
2. the decision rule's (`methods.stream_rules`): (t, e1, e2, sgn, nis) -> (alarm, isolated
   code) and its statistic, with sgn = sign(p1 - p2) of the measured pressures (the
   ``dp_sign`` context of `methods.base.ResidualDetector`).

Both replicate the batch arithmetic in its order (the filters share their per-sample function
with the batch kernels), so alarms and isolated kinds are bit-identical to `detector.run` on
the same trial (tests/methods/test_streaming.py) while the generator stays ok. `run` clears
every alarm of a trial whose generator later diverges (or gives a non-finite residual), which a
stream cannot know in advance: a stream reports ``status`` 'diverged' (or 'error') from the
sample it happens on, raises no alarm from that sample on, and stops the generator.

The whole state (a header, the generator's state, the rule's) is one float64 array handed to
one numba function per sample (a numba call's cost grows with its number of arguments). Its
size is fixed at `start` (rings of the rule's windows and a buffer of the samples up to the
reference end, see `methods.stream_rules`), so memory does not grow with the stream, and the
cost per sample is constant (plus a one-off pass over the buffer at the reference end).

`step` returns ``alarm`` (bool, the raw alarm: the metrics count one that holds ``hold_s``),
``isolated`` (int, -1 or a label code of `datasets.faults.KINDS`) and ``statistic``, a tuple of
the rule's statistic at the sample (`methods.stream_rules`: the moving averages of |e1|, |e2|
in Pa for ``decision=ma``; the four channel statistics and the combined alarm statistic for
cusum, glr, chi2; z_el1, z_el2, z_i and their max for the leak-augmented EKF, ekf_aug, which is
its own rule and streams the same way: `methods.ekf_aug.kernel.ekf_aug_sample` is the one step
of its batch kernel too). Samples must come at the calibration's period: a gap or another rate
raises ValueError.
"""
from __future__ import annotations

import numpy as np
from numba import njit, types

from methods import stream_cache  # noqa: F401  (first: the cache locator)
from methods import stream_rules as SR
from methods.arx.stream import arx_step
from methods.base import ResidualDetector
from methods.ekf.stream import ekf_step
from methods.ekf_aug.stream import ekf_aug_step
from methods.linear_kf.stream import lkf_step
from methods.observer.stream import observer_step
from methods.stream_common import ST_OK, STATUS

__all__ = ["Stream", "start"]

# The generator steps `_step` can call, by their index here (an integer code held in the
# state): the numba step is compiled once, ahead of any detector, so it names them statically.
GENERATOR_STEPS = (ekf_step, lkf_step, arx_step, observer_step, ekf_aug_step)
G_EKF, G_LKF, G_ARX, G_OBSERVER, G_EKF_AUG = range(len(GENERATOR_STEPS))

# Header of the state array.
(H_J, H_T0, H_DT, H_HALF, H_GCODE, H_RCODE, H_GOFF, H_ROFF, H_STATUS, H_NSTAT,
 H_STAT) = range(11)
H_SIZE = H_STAT + 5
ERR_GRID = -2


@njit(types.UniTuple(types.int64, 2)(types.float64[::1], types.float64, types.float64,
                                     types.float64, types.float64, types.float64), cache=True)
def _step(buf, t, u, x, p1, p2):
    """One sample of the stream on its state ``buf``: returns (alarm 0/1, isolated code), or
    (0, ERR_GRID) for a sample off the sample grid, (0, stream_rules.ERR_BUFFER) if the
    stream began too early for its reference buffer."""
    j = int(buf[H_J])
    if j == 0:
        buf[H_T0] = t
    elif abs((t - buf[H_T0]) - j * buf[H_DT]) > buf[H_HALF]:
        return 0, ERR_GRID
    # ---- the residual generator ----
    st = int(buf[H_STATUS])
    nan = np.nan
    e1 = nan
    e2 = nan
    nis = nan
    if st == ST_OK:
        g = int(buf[H_GOFF])
        code = int(buf[H_GCODE])
        if code == G_EKF:
            st, e1, e2, nis = ekf_step(buf, g, j, u, x, p1, p2)
        elif code == G_LKF:
            st, e1, e2, nis = lkf_step(buf, g, j, u, x, p1, p2)
        elif code == G_ARX:
            st, e1, e2, nis = arx_step(buf, g, j, u, x, p1, p2)
        elif code == G_OBSERVER:
            st, e1, e2, nis = observer_step(buf, g, j, u, x, p1, p2)
        else:
            st, e1, e2, nis = ekf_aug_step(buf, g, j, u, x, p1, p2)
        buf[H_STATUS] = st
    dp = p1 - p2
    sgn = 1.0 if dp > 0.0 else (-1.0 if dp < 0.0 else 0.0)
    # ---- the decision rule ----
    r = int(buf[H_ROFF])
    rcode = int(buf[H_RCODE])
    if rcode == SR.R_MA:
        alarm, iso = SR.ma_step(buf, r, t, e1, e2, H_STAT)
    elif rcode == SR.R_ZSCORE:
        alarm, iso = SR.zscore_step(buf, r, t, H_STAT)
    else:
        alarm, iso = SR.signed_step(buf, r, t, e1, e2, sgn, nis, H_STAT)
        if iso == SR.ERR_BUFFER:
            return 0, iso
    buf[H_J] = j + 1
    if st != ST_OK:
        return 0, -1
    return (1 if alarm else 0), iso


class Stream:
    """The streaming form of a fitted residual detector (see the module doc)."""

    def __init__(self, detector):
        gcode = _generator_code(detector)
        if not isinstance(detector, ResidualDetector):  # a scorer: its own rule, on its outputs
            rule = detector
            dt = float(detector.dt_s_)
            gstate = detector.stream_state(dt)
            rcode, n_stat = SR.R_ZSCORE, 4
            rstate = SR.zscore_state(detector, H_SIZE + type(detector).stream_output_offset)
        else:
            rule = detector.decision_
            dt = float(rule.dt_s_)
            needs = tuple(getattr(rule, "needs", ()))
            gstate = detector.stream_state(dt, needs)
            rcode, rstate, n_stat = SR.rule_stream_state(rule, dt)
        head = np.zeros(H_SIZE)
        head[H_DT] = dt
        head[H_HALF] = 0.5 * dt
        head[H_GCODE], head[H_RCODE] = gcode, rcode
        head[H_GOFF] = H_SIZE
        head[H_ROFF] = H_SIZE + gstate.size
        head[H_NSTAT] = n_stat
        self.buf = np.ascontiguousarray(np.concatenate([head, gstate, rstate]))
        self.dt_s = dt
        self.n_statistic = n_stat
        self.method = getattr(detector, "name", type(detector).__name__)
        self.rule = getattr(rule, "name", type(rule).__name__)

    @property
    def n_samples(self) -> int:
        return int(self.buf[H_J])

    @property
    def status(self) -> str:
        return STATUS[int(self.buf[H_STATUS])]

    @property
    def memory_bytes(self) -> int:
        return self.buf.nbytes

    def step(self, t_s, u_v, x_m, p1_pa, p2_pa):
        """(alarm, isolated, statistic) after the sample at t_s (s) with input u_v (V),
        position x_m (m) and pressures p1_pa, p2_pa (Pa)."""
        alarm, iso = _step(self.buf, t_s, u_v, x_m, p1_pa, p2_pa)
        if iso < -1:
            self._raise(iso, t_s)
        b = self.buf
        if self.n_statistic == 2:
            return alarm == 1, iso, (b[H_STAT], b[H_STAT + 1])
        if self.n_statistic == 4:
            return alarm == 1, iso, (b[H_STAT], b[H_STAT + 1], b[H_STAT + 2], b[H_STAT + 3])
        return alarm == 1, iso, (b[H_STAT], b[H_STAT + 1], b[H_STAT + 2], b[H_STAT + 3],
                                 b[H_STAT + 4])

    def _raise(self, code, t_s):
        j = self.n_samples
        if code == ERR_GRID:
            raise ValueError(f"sample {j} at t = {t_s} s is off the {self.dt_s:g} s grid "
                             f"started at {self.buf[H_T0]} s (a gap or another sample rate)")
        raise ValueError(f"sample {j} at t = {t_s} s: the stream began before t = 0 s, earlier "
                         f"than its buffer up to the reference end holds")


def _generator_code(detector) -> int:
    """The index in GENERATOR_STEPS of the detector class's ``stream_step``."""
    step = getattr(type(detector), "stream_step", None)
    for code, known in enumerate(GENERATOR_STEPS):
        if step is known:
            return code
    raise NotImplementedError(f"no streaming generator for {type(detector).__name__}")


def start(detector) -> Stream:
    """The streaming form of a fitted detector whose class streams (``stream_step`` and
    ``stream_state``): a residual method (`methods.base.ResidualDetector`: ekf, ekf_paper,
    linear_kf, arx, observer) with its decision rule (ma, cusum, glr, chi2), or the
    leak-augmented EKF (`methods.ekf_aug.EKFAugDetector`, its own rule). NotImplementedError
    for a detector without one (mlp)."""
    if getattr(type(detector), "stream_step", None) is None:
        kind = "a residual method" if isinstance(detector, ResidualDetector) else \
            "not a residual method"
        raise NotImplementedError(f"no streaming form for {type(detector).__name__} ({kind} "
                                  f"without a stream_step)")
    fitted = "decision_" if isinstance(detector, ResidualDetector) else "threshold_"
    if not hasattr(detector, fitted):
        raise RuntimeError("start() needs a fitted detector")
    return Stream(detector)
