"""Rank methods over cases: Friedman's test and the Nemenyi post-hoc test, and the critical-
difference (CD) diagram, with `autorank` (Demsar 2006).

A score table has one row per case (a block: e.g. a leak kind x size) and one column per
method; every method is scored on every case. Within a case the methods are ranked (1 = best,
ties share their mean rank); a method's mean rank is the mean over the cases. Friedman's test
asks whether any mean ranks differ; two methods differ by Nemenyi's test (family-wise level
alpha) when their mean ranks lie more than the critical difference

    CD = q_alpha sqrt(k (k + 1) / (6 N))

apart (k methods, N cases, q_alpha the studentised range quantile over sqrt 2). The diagram
joins by a bar the methods that do not differ.
"""
from __future__ import annotations

import contextlib
import io
import warnings
from pathlib import Path

import pandas as pd

__all__ = ["MIN_CASES", "mean_ranks", "plot", "rank"]

MIN_CASES = 5  # autorank needs at least this many blocks


def rank(scores: pd.DataFrame, lower_is_better: bool = True, alpha: float = 0.05):
    """autorank's result (``rankdf`` with ``meanrank``, ``pvalue``, ``cd``) of the score table,
    forced to the non-parametric path (Friedman + Nemenyi): scores such as delays with misses
    are neither normal nor homoscedastic, and ranks need neither."""
    from autorank import autorank  # here: statsmodels' import costs a second other reports skip

    if len(scores) < MIN_CASES or scores.shape[1] < 3:
        raise ValueError(f"a CD ranking needs >= {MIN_CASES} cases and >= 3 methods, "
                         f"got {len(scores)} x {scores.shape[1]}")
    # quiet: autorank prints its result, and its normality checks warn on tied columns, which
    # the forced non-parametric path never uses
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return autorank(scores.astype(float), alpha=alpha, verbose=False,
                        order="ascending" if lower_is_better else "descending",
                        force_mode="nonparametric")


def mean_ranks(result) -> pd.Series:
    """Mean rank per method (1 = best), best first."""
    return result.rankdf["meanrank"].sort_values()


def plot(result, path: Path, title: str = "") -> None:
    """The CD diagram of `rank`'s result, drawn even when Friedman's test finds no difference
    (then one bar joins every method), at 100 dpi."""
    from autorank import plot_stats

    from benchmark.figures import pyplot

    plt = pyplot()
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ax = plot_stats(result, allow_insignificant=True)
    fig = ax.get_figure()
    if title:  # above the CD scale bar, which sits at the top of the axes
        fig.suptitle(title, fontsize=10, y=1.1)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
