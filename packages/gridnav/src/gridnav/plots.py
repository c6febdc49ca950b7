"""Figures of a homing run: error against outbound length per estimator, example paths, the probes.

Functions take the summary rows (:func:`gridnav.summary.summarise`) or path arrays and return a matplotlib Figure.
"""

from __future__ import annotations

import numpy as np

from gridnav.arena import Arena

__all__ = ["error_vs_outbound", "example_paths", "probes_figure", "COLOURS"]

COLOURS = {"oracle": "#222222", "odometry": "#1f77b4", "place": "#d62728", "readout": "#ff7f0e",
           "untrained": "#9467bd"}


def _figure(*args, **kwargs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)


def error_vs_outbound(rows: list[dict]):
    """Final distance (mean, 95 % CI) and success within 1 m against outbound length: one column per noise scale."""
    from matplotlib.ticker import NullFormatter

    rows = [r for r in rows if r["probe"] == "none"]
    noises = sorted({r["noise_scale"] for r in rows})
    fig, axes = _figure(2, len(noises), figsize=(4.2 * len(noises), 6.4), squeeze=False, sharex=True)
    for j, ns in enumerate(noises):
        for est in COLOURS:
            sel = sorted((r for r in rows if r["noise_scale"] == ns and r["estimator"] == est),
                         key=lambda r: r["outbound_m"])
            if not sel:
                continue
            x = np.array([r["outbound_m"] for r in sel])
            for i, (val, lo, hi) in enumerate((("final_m", "final_lo", "final_hi"),
                                               ("success_1m", "success_1m_lo", "success_1m_hi"))):
                y = np.array([r[val] for r in sel])
                err = np.abs(np.array([[r[lo] for r in sel], [r[hi] for r in sel]]) - y)
                axes[i, j].errorbar(x, y, yerr=err, marker="o", ms=4, capsize=3, color=COLOURS[est], label=est)
        axes[0, j].set_title(f"odometry noise {ns:g}× default")
        axes[0, j].set_ylabel("final distance to home (m)")
        axes[1, j].set_ylabel("trials ending within 1 m")
        axes[1, j].set_ylim(-0.03, 1.03)
        axes[1, j].set_xlabel("outbound path (m)")
        axes[1, j].set_xscale("log")
        axes[1, j].set_xticks(sorted({r["outbound_m"] for r in rows}))
        axes[1, j].set_xticklabels([f"{v:g}" for v in sorted({r["outbound_m"] for r in rows})])
        axes[1, j].xaxis.set_minor_formatter(NullFormatter())
        axes[0, j].set_yscale("log")  # the untrained null sits far above: a log axis keeps the others apart
        axes[0, j].set_yticks([0.25, 0.5, 1, 2, 4], ["0.25", "0.5", "1", "2", "4"])
        axes[0, j].yaxis.set_minor_formatter(NullFormatter())
        axes[1, j].axhline(0.9, color="0.7", lw=0.8, ls="--")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("homing: mean final distance and success (95 % CI), networks pooled")
    fig.tight_layout()
    return fig


def example_paths(paths: dict, arena: Arena, *, trials: int = 3, title: str = ""):
    """Outbound (grey) and each estimator's return path (true positions) of the first ``trials`` trials."""
    idx = sorted({int(k.split("/")[0]) for k in paths})[:trials]
    fig, axes = _figure(1, len(idx), figsize=(4.2 * len(idx) + 1.4, 4.4), squeeze=False)
    ring = np.vstack([arena.boundary, arena.boundary[:1]])
    for ax, i in zip(axes[0], idx, strict=True):
        ax.plot(ring[:, 0], ring[:, 1], color="k", lw=1)
        for hole in arena.holes:
            h = np.vstack([hole, hole[:1]])
            ax.fill(h[:, 0], h[:, 1], color="0.8")
        out = paths[f"{i}/outbound"]
        ax.plot(out[:, 0], out[:, 1], color="0.75", lw=0.8, label="outbound")
        for est, colour in COLOURS.items():
            p = paths.get(f"{i}/{est}")
            if p is not None:
                ax.plot(p[:, 0], p[:, 1], color=colour, lw=1.4, label=est)
                ax.plot(p[-1, 0], p[-1, 1], "o", color=colour, ms=4)
        ax.plot(out[1, 0], out[1, 1], "*", color="gold", mec="k", ms=14, label="home", zorder=5)
        ax.plot(out[-1, 0], out[-1, 1], "s", color="w", mec="k", ms=6, label="homing starts", zorder=5)
        ax.set_aspect("equal")
        ax.set_title(f"trial {i}", fontsize=9)
        ax.axis("off")
    axes[0, -1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def probes_figure(rows: list[dict]):
    """Success within 1 m of the goal used, per probe, for the estimators that read g (and the others' fake goal)."""
    probes = [p for p in ("none", "fake_goal", "lesion_top", "lesion_random") if any(r["probe"] == p for r in rows)]
    ref = [r for r in rows if r["probe"] != "none"]
    if not ref:
        return None
    at = (ref[0]["noise_scale"], ref[0]["outbound_m"])
    fig, ax = _figure(figsize=(7.5, 3.8))
    ests = [e for e in COLOURS if any(r["estimator"] == e and r["probe"] != "none" for r in rows)]
    width = 0.8 / max(len(ests), 1)
    for j, probe in enumerate(probes):
        here = [r for e in ests for r in rows if r["probe"] == probe and r["estimator"] == e
                and (r["noise_scale"], r["outbound_m"]) == at]
        for k, r in enumerate(here):  # the bars of a group centred on its tick
            x = j + (k - (len(here) - 1) / 2) * width
            ax.bar(x, r["success_1m"], width, color=COLOURS[r["estimator"]], label=r["estimator"])
            ax.errorbar(x, r["success_1m"], yerr=[[r["success_1m"] - r["success_1m_lo"]],
                                                   [r["success_1m_hi"] - r["success_1m"]]], color="k", capsize=2)
            if probe == "fake_goal":
                ax.plot(x, r["home_1m"], "v", color="k", ms=5)
    ax.set_xticks(range(len(probes)))
    ax.set_xticklabels([p.replace("_", " ") for p in probes])
    ax.set_ylabel("within 1 m of the goal used")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"probes at {at[1]:g} m outbound, noise {at[0]:g}× (▼ fake goal: ended within 1 m of home)",
                 fontsize=9)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    ax.legend(uniq.values(), uniq.keys(), fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return fig
