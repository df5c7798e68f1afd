"""The per-sample function of a stream, as a template (`methods.streaming.composed_step`).

Not imported as it is: for each (generator step, rule step) pair `composed_step` writes a copy
of this module with the three names below bound to them (`generator_step`, `rule_step`: a
method's and a rule's module-level numba functions; `PREDICTS_MISSING`: the method's
``predicts_missing``), and imports that copy. numba then caches each composition on disk like
any other kernel: a stream loads it in milliseconds instead of compiling it in every process.

``step(buf, t, u, x, p1, p2) -> (flags, isolated code)``, flags = alarm (0/1) + BAD_FLAG (2) for
a bad sample: the generator's step on its state
at buf[H_SIZE:] while its status is ok, then the rule's on its state at buf[buf[H_ROFF]:];
(0, ERR_GRID) for a sample off the grid started at the first finite time, (0, code) for a
rule's error code (< -1). A bad sample (`methods.bad_samples`) is skipped: the generator, once
started, steps through it with the last good input and, as measurements, NaN
(``PREDICTS_MISSING``: it predicts through them) or the last good sample's (else); the rule is
not called and the last good sample's alarm and code are returned, with BAD_FLAG.
"""
import math

import numpy as np
from numba import njit

from methods.stream_common import ST_OK
from methods.streaming import (ERR_GRID, H_ALARM, H_BAD, H_DT, H_GJ, H_HALF, H_ISO, H_J, H_NBAD,
                               H_P1, H_P2, H_ROFF, H_SIZE, H_SO, H_STATUS, H_T0, H_T0SET, H_U, H_X,
                               BAD_FLAG, sample_ok)

# @sources
generator_step = None  # @generator
rule_step = None  # @rule
PREDICTS_MISSING = True  # @predicts_missing


@njit(cache=True)
def step(buf, t, u, x, p1, p2):
    j = int(buf[H_J])
    if buf[H_T0SET] == 0.0:
        if math.isfinite(t):
            buf[H_T0] = t - j * buf[H_DT]
            buf[H_T0SET] = 1.0
    elif math.isfinite(t) and abs((t - buf[H_T0]) - j * buf[H_DT]) > buf[H_HALF]:
        return 0, ERR_GRID
    st = int(buf[H_STATUS])
    gj = int(buf[H_GJ])
    if not sample_ok(buf, t, u, x, p1, p2):
        buf[H_BAD] = 1.0
        buf[H_NBAD] += 1.0
        buf[H_J] = j + 1
        if gj > 0 and st == ST_OK:
            if PREDICTS_MISSING:  # no measurement: the prior is predicted through
                st = generator_step(buf, H_SIZE, gj, buf[H_U], np.nan, np.nan, np.nan)[0]
            else:  # the last good sample again
                st = generator_step(buf, H_SIZE, gj, buf[H_U], buf[H_X], buf[H_P1],
                                    buf[H_P2])[0]
            buf[H_STATUS] = st
            buf[H_GJ] = gj + 1
        if st != ST_OK:
            return BAD_FLAG, -1
        return BAD_FLAG + int(buf[H_ALARM]), int(buf[H_ISO])
    buf[H_BAD] = 0.0
    buf[H_U] = u
    buf[H_X] = x
    buf[H_P1] = p1
    buf[H_P2] = p2
    e1 = np.nan
    e2 = np.nan
    nis = np.nan
    if st == ST_OK:
        st, e1, e2, nis = generator_step(buf, H_SIZE, gj, u, x, p1, p2)
        buf[H_STATUS] = st
        buf[H_GJ] = gj + 1
        if st == ST_OK and (math.isnan(e1) or math.isnan(e2)):
            # no residual on an ok generator (an ARX model's regressors hold a skipped
            # sample): the rule holds, as for a bad sample
            buf[H_J] = j + 1
            return int(buf[H_ALARM]), int(buf[H_ISO])
    dp = p1 - p2
    sgn = 1.0 if dp > 0.0 else (-1.0 if dp < 0.0 else 0.0)
    alarm, iso = rule_step(buf, int(buf[H_ROFF]), t, e1, e2, sgn, nis, int(buf[H_SO]))
    if iso < -1:
        return 0, iso
    buf[H_J] = j + 1
    if st != ST_OK:
        alarm, iso = 0, -1
    buf[H_ALARM] = alarm
    buf[H_ISO] = iso
    return alarm, iso
