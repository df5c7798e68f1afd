"""Some methods' rows of a committed table replaced, the others read back (``--update``).

A report's rows are computed per method from that method's own trials (a calibration cell,
a robustness rate, a confusion count), so a table whose other methods are as they were is
the table a full run would give, once any statistic taken over the whole table is redone
(the calibration's Holm test: `benchmark.reports.calibration.replace_rows`). Used by
`benchmark.reports.calibration --update` and `benchmark.reports.robustness --update`.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

__all__ = ["replace_rows", "require_tables"]


def require_tables(*paths) -> None:
    """ValueError ("PATH: no table to update", one line) for the first of ``paths`` that does
    not exist: checked before any work, so that an update fails before it runs."""
    for path in paths:
        if not Path(path).exists():
            raise ValueError(f"{path}: no table to update")


def replace_rows(previous: pd.DataFrame, new: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """``previous`` with every row of ``new``'s methods replaced by ``new``'s rows: a row
    whose ``keys`` (column names, ``method`` among them) the previous table held takes that
    row's place, any other goes after the previous rows, in ``new``'s order."""
    previous = previous.reset_index(drop=True)
    keys = [k for k in keys if k in new.columns and k in previous.columns]
    place = {tuple(r): i for i, r in enumerate(previous[keys].itertuples(index=False))}
    kept = previous[~previous["method"].isin(set(new["method"]))]
    at = [place.get(tuple(r), len(previous) + i)
          for i, r in enumerate(new[keys].itertuples(index=False))]
    out = pd.concat([kept.assign(_at=kept.index.to_numpy()), new.assign(_at=at)],
                    ignore_index=True)
    return out.sort_values("_at", kind="stable").drop(columns="_at").reset_index(drop=True)
