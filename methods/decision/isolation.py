"""Isolation rules: the label code of the leak kind from a rule's changes, per sample.

Label codes are `datasets.faults.CODES`: 0 healthy, 1 external_1, 2 external_2, 3 internal;
NO_DECISION (-1) in ``isolated`` means "no decision" (no alarm at that sample). Each rule has an
array form, used by the batch on whole trials, and a per-sample numba form (`ratio_code`,
`paper_code`, `signed_code`), used by the streams and the batch kernels.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from datasets.faults import CODES

__all__ = ["EXTERNAL_1", "EXTERNAL_2", "HEALTHY", "INTERNAL", "NO_DECISION", "isolate_paper",
           "isolate_ratio", "isolate_signed", "paper_code", "ratio_code", "signed_code",
           "signed_evidence"]

HEALTHY, EXTERNAL_1, EXTERNAL_2, INTERNAL = (CODES[k] for k in ("none", "external_1", "external_2",
                                                               "internal"))
NO_DECISION = -1


def isolate_ratio(change, ratio: float) -> np.ndarray:
    """The default ratio rule on the changes ``(..., >=2)`` d1, d2 (Pa) of the two chambers.

    external_1 if d1 > 0 and d1 > ratio * max(d2, 0); external_2 if d2 > 0 and
    d2 > ratio * max(d1, 0); otherwise internal (both rise comparably, or both fall).

    Why it works: an external leak takes flow out of one chamber only, so with a filter whose
    pressure process noise is high the innovation grows mainly in that chamber's pressure; an
    internal leak moves flow from one chamber into the other, coupling both. A fall of both is
    the internal leak's signature where it damps the oscillating plant's limit cycle. With
    ratio >= 1 the two external cases exclude each other.
    """
    d1, d2 = change[..., 0], change[..., 1]
    ext1 = (d1 > 0) & (d1 > ratio * np.maximum(d2, 0))
    ext2 = (d2 > 0) & (d2 > ratio * np.maximum(d1, 0))
    return np.where(ext1, EXTERNAL_1, np.where(ext2, EXTERNAL_2, INTERNAL)).astype(np.int8)


@njit(cache=True, inline="always")
def ratio_code(d1, d2, ratio):
    """`isolate_ratio` of one sample's changes d1, d2."""
    ext1 = (d1 > 0) and (d1 > ratio * max(d2, 0.0))
    ext2 = (d2 > 0) and (d2 > ratio * max(d1, 0.0))
    return 1 if ext1 else (2 if ext2 else 3)


def isolate_paper(change, per_channel_threshold) -> np.ndarray:
    """The paper's rule as printed, on ``change (..., >=2)`` (Pa) against thresholds (c,) (Pa).

    A chamber "rises" when its change exceeds its own threshold: only chamber 1 rises ->
    external_1; only chamber 2 -> external_2; both -> internal. When the combined alarm fired
    but neither chamber rose (a two-sided rule alarmed on a fall) the paper has no answer; we
    say internal, as the default rule does for falls (an internal leak lowers the residuals on
    the oscillating plant).
    """
    up1 = change[..., 0] > per_channel_threshold[0]
    up2 = change[..., 1] > per_channel_threshold[1]
    return np.where(up1 & ~up2, EXTERNAL_1,
                    np.where(up2 & ~up1, EXTERNAL_2, INTERNAL)).astype(np.int8)


@njit(cache=True, inline="always")
def paper_code(d1, d2, threshold1, threshold2):
    """`isolate_paper` of one sample's changes d1, d2 against the per-chamber thresholds."""
    up1 = d1 > threshold1
    up2 = d2 > threshold2
    return 1 if (up1 and not up2) else (2 if (up2 and not up1) else 3)


def signed_evidence(change) -> np.ndarray:
    """(..., 3) evidence for [external_1, external_2, internal] from signed changes (..., 4) of
    the channels [e1, e2, s1, s2] (any unit common to the four, e.g. reference stds), with
    s_i = e_i * sign(p1 - p2).

    With the falls a1 = -d_e1, a2 = -d_e2, b1 = -d_s1 and the rise b2 = +d_s2:
    internal = min(b1, b2); external_1 = a1 - max(b2, 0); external_2 = a2 - max(b1, 0).

    Why: the residual is measurement minus the filter's prediction, and a leak takes flow the
    filter does not know of. An external leak lowers its chamber's pressure below the
    prediction, so that chamber's residual falls (at every sample: the drop p_i - pe never
    changes sign). An internal leak moves flow k_i (p1 - p2) from chamber 1 into chamber 2: it
    lowers p1 and raises p2 along sign(p1 - p2), so s1 = e1 * sign falls and s2 = e2 * sign
    rises, while e1, e2 alternate with the sign of the drop. Where the sign stays put over the
    window, an internal leak also lowers e1 (or e2) as an external leak would; what tells them
    apart is the other chamber's sign-corrected rise (s2 rising: internal, not external_1; s1
    falling: internal, not external_2), hence the penalties.
    """
    change = np.asarray(change, dtype=np.float64)
    a1, a2 = -change[..., 0], -change[..., 1]
    b1, b2 = -change[..., 2], change[..., 3]
    return np.stack([a1 - np.maximum(b2, 0.0), a2 - np.maximum(b1, 0.0),
                     np.minimum(b1, b2)], axis=-1)


def isolate_signed(change) -> np.ndarray:
    """The signed rule: the label code of the largest `signed_evidence` (ties: the lower code).

    ``change (..., 4)``: signed changes of [e1, e2, s1, s2]. Codes 1, 2, 3 = external_1,
    external_2, internal; a pattern that fits none (e.g. a rise of e1) still gets the kind
    whose evidence is least negative, so every alarmed sample has a decision.
    """
    return (np.argmax(signed_evidence(change), axis=-1) + 1).astype(np.int8)


@njit(cache=True, inline="always")
def signed_code(a1, a2, b1, b2):
    """`isolate_signed` of one sample from the falls a1 (e1), a2 (e2), b1 (s1) and the rise
    b2 (s2); ties go to the lower code."""
    code = 1
    top = a1 - (b2 if b2 > 0.0 else 0.0)
    ev = a2 - (b1 if b1 > 0.0 else 0.0)
    if ev > top:
        code = 2
        top = ev
    ev = b1 if b1 < b2 else b2
    if ev > top:
        code = 3
    return code
