"""On-line monitoring: a fitted residual detector's streaming form (issue 11).

    stream = start(detector)      # any fitted ResidualDetector, with any rule it supports,
                                  # or the leak-augmented EKF (ekf_aug)
    alarm, isolated, statistic = stream.step(t_s, u_v, x_m, p1_pa, p2_pa)

A stream composes two per-sample steps on one constant state:

1. the residual generator's (`methods.stream_generators`): the measured sample (SI: s, V, m,
   Pa, Pa) -> its status and the chamber residuals e1, e2 (Pa), plus the NIS if the rule needs
   it;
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
its own rule and streams the same way: `methods.ekf_aug_kernel.ekf_aug_sample` is the one step
of its batch kernel too). Samples must come at the calibration's period: a gap or another rate
raises ValueError.
"""
from __future__ import annotations

import numpy as np
from numba import njit, types

from methods import stream_cache  # noqa: F401  (first: the cache locator)
from methods import stream_generators as SG
from methods import stream_rules as SR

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
    if st == SG.ST_OK:
        g = int(buf[H_GOFF])
        code = int(buf[H_GCODE])
        if code == SG.G_EKF:
            st, e1, e2, nis = SG.ekf_gen(buf, g, j, u, x, p1, p2)
        elif code == SG.G_LKF:
            st, e1, e2, nis = SG.lkf_gen(buf, g, j, u, x, p1, p2)
        elif code == SG.G_ARX:
            st, e1, e2, nis = SG.arx_gen(buf, g, j, u, x, p1, p2)
        elif code == SG.G_OBSERVER:
            st, e1, e2, nis = SG.observer_gen(buf, g, j, u, x, p1, p2)
        else:
            st, e1, e2, nis = SG.ekf_aug_gen(buf, g, j, u, x, p1, p2)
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
    if st != SG.ST_OK:
        return 0, -1
    return (1 if alarm else 0), iso


class Stream:
    """The streaming form of a fitted residual detector (see the module doc)."""

    def __init__(self, detector):
        from methods.ekf_aug import EKFAugDetector

        if isinstance(detector, EKFAugDetector):  # its own decision rule, on its own outputs
            rule = detector
            dt = float(detector.dt_s_)
            gcode, gstate = SG.generator_stream_state(detector, dt)
            rcode, n_stat = SR.R_ZSCORE, 4
            rstate = SR.zscore_state(detector, H_SIZE + SG.X_OUT)
        else:
            rule = detector.decision_
            dt = float(rule.dt_s_)
            needs = tuple(getattr(rule, "needs", ()))
            gcode, gstate = SG.generator_stream_state(detector, dt, needs)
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
        return SG.STATUS[int(self.buf[H_STATUS])]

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


def start(detector) -> Stream:
    """The streaming form of a fitted residual detector (`methods.base.ResidualDetector`:
    ekf, ekf_paper, linear_kf, arx, observer) with its decision rule (ma, cusum, glr, chi2),
    or of the leak-augmented EKF (`methods.ekf_aug.EKFAugDetector`, its own rule).
    NotImplementedError for a detector without one (mlp)."""
    from methods.base import ResidualDetector
    from methods.ekf_aug import EKFAugDetector

    if isinstance(detector, EKFAugDetector):
        if not hasattr(detector, "threshold_"):
            raise RuntimeError("start() needs a fitted detector")
        return Stream(detector)
    if not isinstance(detector, ResidualDetector):
        raise NotImplementedError(f"no streaming form for {type(detector).__name__} "
                                  f"(not a residual method)")
    if not hasattr(detector, "decision_"):
        raise RuntimeError("start() needs a fitted detector")
    return Stream(detector)
