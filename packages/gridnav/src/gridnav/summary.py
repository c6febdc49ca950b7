"""The homing table summarised per condition, with 95 % confidence intervals.

Means get a percentile bootstrap over trials (resampled within each network, so that every seed keeps its
weight); proportions the Wilson score interval. Pure functions over columns.
"""

from __future__ import annotations

import numpy as np

__all__ = ["wilson", "bootstrap_mean", "summarise", "markdown"]

Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval ``(low, high)`` of a proportion ``successes / n`` (NaNs for n = 0)."""
    if n == 0:
        return float("nan"), float("nan")
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return float(min(centre - half, p)), float(max(centre + half, p))  # rounding never leaves p outside


def bootstrap_mean(values, groups=None, *, n_boot: int = 2000, seed: int = 0) -> tuple[float, float]:
    """Percentile 95 % interval of the mean of ``values`` (n,), resampling within each of ``groups`` (n,)."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 0:
        return float("nan"), float("nan")
    g = np.zeros(len(v), dtype=np.int64) if groups is None else np.unique(np.asarray(groups), return_inverse=True)[1]
    rng = np.random.default_rng(seed)
    means = np.zeros(n_boot)
    for k in np.unique(g):
        idx = np.flatnonzero(g == k)
        means += v[idx][rng.integers(0, len(idx), (n_boot, len(idx)))].sum(1)
    means /= len(v)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


KEYS = ("probe", "noise_scale", "outbound_m", "estimator")


def summarise(columns: dict, *, seed: int = 0) -> list[dict]:
    """One row per (probe, noise, outbound, estimator), networks pooled.

    Parameters
    ----------
    columns : dict of name -> sequence
        The homing table (``pyarrow.Table.to_pydict()``).

    Returns
    -------
    list of dict
        ``n``, ``networks``; ``final_m`` (mean), its ``final_lo``/``final_hi``, ``final_median_m``; ``success_0_5m``,
        ``success_1m`` (fractions) with Wilson ``_lo``/``_hi``; ``spl`` with bootstrap ``spl_lo``/``spl_hi``;
        ``angle_error_deg`` (median |angle error| at the start of homing), ``vector_error_m`` (median);
        ``success_1m_by_network`` {network: fraction}; for the fake goal ``home_1m`` (ending within 1 m of home).
    """
    cols = {k: np.asarray(v) for k, v in columns.items()}
    keys = np.stack([cols[k].astype(str) for k in KEYS], axis=1)
    order: list[tuple] = []
    seen = set()
    for key_row in map(tuple, keys):
        if key_row not in seen:
            seen.add(key_row)
            order.append(key_row)
    out: list[dict] = []
    for key in order:
        m = np.all(keys == np.array(key), axis=1)
        n = int(m.sum())
        nets = cols["network"][m]
        final = cols["final_distance_m"][m].astype(float)
        row: dict = {k: cols[k][m][0].item() for k in KEYS}
        row.update(n=n, networks=int(len(np.unique(nets))), final_m=float(final.mean()),
                   final_median_m=float(np.median(final)))
        row["final_lo"], row["final_hi"] = bootstrap_mean(final, nets, seed=seed)
        for s in ("success_0_5m", "success_1m"):
            k = int(cols[s][m].astype(bool).sum())
            row[s] = k / n
            row[f"{s}_lo"], row[f"{s}_hi"] = wilson(k, n)
        spl = cols["spl"][m].astype(float)
        row["spl"] = float(spl.mean())
        row["spl_lo"], row["spl_hi"] = bootstrap_mean(spl, nets, seed=seed)
        row["angle_error_deg"] = float(np.degrees(np.median(np.abs(cols["angle_error_rad"][m].astype(float)))))
        row["vector_error_m"] = float(np.median(cols["vector_error_m"][m].astype(float)))
        row["success_1m_by_network"] = {str(net): float(cols["success_1m"][m][nets == net].astype(bool).mean())
                                        for net in np.unique(nets)}
        home = int((cols["distance_to_home_m"][m].astype(float) <= 1.0).sum())
        row["home_1m"] = home / n
        out.append(row)
    return out


def markdown(rows: list[dict]) -> str:
    """The summary as a Markdown table (what ``summary.md`` holds)."""
    head = ("| probe | noise | outbound m | estimator | n | final distance m, mean [95 % CI] | median | "
            "within 0.5 m | within 1 m [95 % CI] | SPL [95 % CI] | angle error ° (median) | within 1 m, per network |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        per = ", ".join(f"{v:.2f}" for v in r["success_1m_by_network"].values())
        lines.append(
            f"| {r['probe']} | {r['noise_scale']:g} | {r['outbound_m']:g} | {r['estimator']} | {r['n']} | "
            f"{r['final_m']:.2f} [{r['final_lo']:.2f}, {r['final_hi']:.2f}] | {r['final_median_m']:.2f} | "
            f"{r['success_0_5m']:.2f} | {r['success_1m']:.2f} [{r['success_1m_lo']:.2f}, {r['success_1m_hi']:.2f}] | "
            f"{r['spl']:.2f} [{r['spl_lo']:.2f}, {r['spl_hi']:.2f}] | {r['angle_error_deg']:.0f} | {per} |")
    return "\n".join(lines) + "\n"
