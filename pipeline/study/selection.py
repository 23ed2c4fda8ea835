"""Choosing which designs to switch between, from a table of their measures."""
from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["choose_pair"]


def choose_pair(table, by=("load",)):
    """The thesis's selection rule for switching (Ch. 7 §7.2): "one LQR is better for peak
    overshoot while other LQR is better for settling time".

    Per group: K1 = the design with the smallest mean |Mp| over the experiments, K2 = of
    the other designs, the one with the smallest mean Ts (2 % band).
    """
    rows = []
    for key, group in table.groupby(list(by), sort=False):
        score = group.groupby("design", sort=False).agg(
            mean_abs_Mp=("Mp", lambda v: float(np.mean(np.abs(v)))),
            mean_Ts2=("Ts2", "mean"))
        k1 = score["mean_abs_Mp"].idxmin()
        k2 = score.drop(index=k1)["mean_Ts2"].idxmin()
        key = key if isinstance(key, tuple) else (key,)
        rows.append({**dict(zip(by, key)), "K1": k1, "K2": k2,
                     **{f"|Mp| {d}": score.loc[d, "mean_abs_Mp"] for d in score.index},
                     **{f"Ts2 {d}": score.loc[d, "mean_Ts2"] for d in score.index}})
    return pd.DataFrame(rows)
