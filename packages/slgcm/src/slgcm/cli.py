"""``slgcm-export`` and ``slgcm-eval``: command-line tools over trained checkpoints.

Bad input prints one line on stderr and exits with status 2; nothing is written under the final name until it is
complete.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from slgcm.errors import SlgcmError

__all__ = ["export_app", "eval_app", "export_main", "eval_main"]

export_app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
eval_app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)


def _fail(prog: str, exc: Exception) -> None:
    print(f"{prog}: error: {exc}", file=sys.stderr)
    raise typer.Exit(2)


@export_app.command()
def export(
    ckpt: Annotated[Path, typer.Argument(help="checkpoint written by slgcm-train (e.g. checkpoints/last.ckpt)")],
    data: Annotated[Path, typer.Option("--data", help="dataset directory (datasets/FORMAT.md)")],
    out: Annotated[Path, typer.Option("--out", help="output file: .h5, .npz or .parquet")] = Path("acts.h5"),
    split: Annotated[str, typer.Option("--split", help="dataset split")] = "eval",
    batch_size: Annotated[int, typer.Option("--batch-size", help="trajectories per forward pass")] = 500,
    max_trajectories: Annotated[int | None, typer.Option("--max-trajectories", help="first n only")] = None,
    target_null: Annotated[Path | None, typer.Option(
        "--target-null", help="also write a null file for gridstats --null: random linear mixtures of the place-cell "
        "targets at the same positions, as many as the linear layer has units (docs/activations.md)")] = None,
    null_seed: Annotated[int, typer.Option("--null-seed", help="seed of the --target-null mixture weights")] = 0,
) -> None:
    """Write linear-layer and LSTM activations, true and decoded poses per step (docs/activations.md)."""
    from slgcm.export import export_activations

    try:
        path = export_activations(ckpt, data, out, split=split, batch_size=batch_size,
                                  max_trajectories=max_trajectories, target_null=target_null, null_seed=null_seed)
    except (SlgcmError, OSError) as exc:
        _fail("slgcm-export", exc)
    print(path)


@eval_app.command()
def evaluate(
    ckpt: Annotated[Path, typer.Argument(help="checkpoint written by slgcm-train")],
    data: Annotated[Path, typer.Option("--data", help="dataset directory; may hold longer trajectories")],
    split: Annotated[str, typer.Option("--split", help="dataset split")] = "eval",
    out: Annotated[Path, typer.Option("--out", help="directory for decoding_error.csv/.png")] = Path("eval"),
    batch_size: Annotated[int, typer.Option("--batch-size")] = 500,
    max_trajectories: Annotated[int | None, typer.Option("--max-trajectories")] = None,
    metrics: Annotated[
        Path | None,
        typer.Option("--metrics", help="training log to plot as training_curves.png; default: the checkpoint's "
                     "run directory's csv/metrics.csv, when there is one"),
    ] = None,
) -> None:
    """Path-integration accuracy: decoding error versus time step (a table and a plot), and the training curves."""
    from slgcm.curves import metrics_beside, plot_training_curves, read_metrics
    from slgcm.evaluate import evaluate as run_eval
    from slgcm.evaluate import plot_errors, write_table

    try:
        result = run_eval(ckpt, data, split=split, batch_size=batch_size, max_trajectories=max_trajectories)
        out.mkdir(parents=True, exist_ok=True)
        table = write_table(result, out / "decoding_error.csv")
        plot = plot_errors(result, out / "decoding_error.png")
        log = metrics or metrics_beside(ckpt)
        curves = plot_training_curves(read_metrics(log), out / "training_curves.png") if log else None
    except (SlgcmError, OSError) as exc:
        _fail("slgcm-eval", exc)
    T = len(result.pos_err_cm)
    print(f"{'step':>6} {'pos_err_cm':>11} {'hd_err_deg':>11}")
    for t in sorted({0, *range(9, T, max(1, T // 10)), T - 1}):
        print(f"{t:>6} {result.pos_err_cm[t]:>11.2f} {result.hd_err_deg[t]:>11.2f}")
    for k, v in result.summary().items():
        print(f"{k}: {v:.2f}")
    print(f"table: {table}" + (f"  plot: {plot}" if plot else "  (install matplotlib for the plot)"))
    if curves:
        print(f"training curves: {curves}")


def export_main() -> None:
    """Entry point of ``slgcm-export``."""
    export_app(prog_name="slgcm-export")


def eval_main() -> None:
    """Entry point of ``slgcm-eval``."""
    eval_app(prog_name="slgcm-eval")
