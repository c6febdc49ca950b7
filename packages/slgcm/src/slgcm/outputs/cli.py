"""``slgcm-export`` and ``slgcm-eval``: command-line tools over trained checkpoints.

Bad input prints one line on stderr and exits with status 2, a failure at run time (a full disk, an unwritable
folder) one line and status 1, SIGINT or SIGTERM one line and 128 + the signal number; nothing is written under
the final name until it is complete, and an interrupted write leaves no temporary file.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

from slgcm.errors import ConfigError, DataWarning, SlgcmError
from slgcm.exits import error_line

__all__ = ["export_app", "eval_app", "export_main", "eval_main", "EXIT_STATUS"]

#: The ``--help`` epilog of every slgcm command.
EXIT_STATUS = ("Exit status: 0 done; 1 failure at run time (full disk, unwritable folder, diverging run: rerun "
               "once fixed, finished files are kept); 2 invalid input (an option, a dataset, a checkpoint); "
               "130/143 interrupted by SIGINT/SIGTERM.")

# (on the commands: a one-command typer app shows the command's epilog, not its own)
export_app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
eval_app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
VERIFY = typer.Option("--verify/--no-verify", help="check each shard's sha256 against the manifest before "
                      "reading it (values are checked either way: finite, positions inside the arena)")


ALLOW_OUTSIDE = typer.Option(
    "--allow-outside", help="run also where positions lie outside the network's training arena (a log recorded "
    "elsewhere), with a one-line warning giving the fraction outside; without it such data are refused. Decoded "
    "positions outside the training arena are meaningless: the place cells cover that arena only")


@contextlib.contextmanager
def _warning_lines(prog: str):
    """Show every :class:`DataWarning` as one line ``PROG: warning: ...`` on stderr, as it is raised."""
    with warnings.catch_warnings():
        warnings.simplefilter("always", DataWarning)
        shown = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, DataWarning):
                print(f"{prog}: warning: {' '.join(str(message).split())}", file=sys.stderr)
            else:
                shown(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield


def _fail(prog: str, exc: Exception, out: Path | None = None) -> None:
    message, code = error_line(exc, out)
    print(f"{prog}: error: {message}", file=sys.stderr)
    raise typer.Exit(code)


@export_app.command(epilog=EXIT_STATUS)
def export(
    ckpt: Annotated[Path, typer.Argument(help="checkpoint written by slgcm-train (e.g. checkpoints/last.ckpt)")],
    data: Annotated[Path | None, typer.Option(
        "--data", help="dataset directory (datasets/FORMAT.md); may be left out with --step-function")] = None,
    out: Annotated[Path, typer.Option("--out", help="output file: .h5, .npz or .parquet")] = Path("acts.h5"),
    split: Annotated[str, typer.Option("--split", help="dataset split")] = "eval",
    batch_size: Annotated[int, typer.Option("--batch-size", help="trajectories per forward pass")] = 500,
    max_trajectories: Annotated[int | None, typer.Option("--max-trajectories", help="first n only")] = None,
    target_null: Annotated[Path | None, typer.Option(
        "--target-null", help="also write a null file for gridstats --null: random linear mixtures of the place-cell "
        "targets at the same positions, as many as the linear layer has units (docs/activations.md)")] = None,
    null_seed: Annotated[int, typer.Option("--null-seed", help="seed of the --target-null mixture weights")] = 0,
    verify: Annotated[bool, VERIFY] = True,
    lstm_cell: Annotated[bool, typer.Option(
        "--lstm-cell", help="also write lstm_cell (N, T, hidden), the LSTM's cell state after every step "
                            "(score it with gridstats score --key lstm_cell); about T times slower to compute")] = False,
    window_steps: Annotated[int | None, typer.Option(
        "--window-steps", help="K: cut each trajectory into its consecutive windows of K steps, each started from "
        "the true pose before it, and write them as trajectories of K steps (how a network trained with "
        "data.window_steps=K is scored); default: whole trajectories")] = None,
    untrained_network: Annotated[bool, typer.Option(
        "--untrained", help="export the network before training instead: the same architecture and seed, weights "
        "drawn afresh (the untrained-network null for settings such as --window-steps)")] = False,
    allow_outside: Annotated[bool, ALLOW_OUTSIDE] = False,
    step_function: Annotated[Path | None, typer.Option(
        "--step-function", help="also (without --data: only) write the network as a TorchScript step function "
        "with its cell centres inside, for running it online (docs/step-function.md)")] = None,
) -> None:
    """Write linear-layer and LSTM activations, true and decoded poses per step (docs/activations.md)."""
    from slgcm.outputs.export import export_activations
    from slgcm.outputs.step_function import write_step_function

    if data is None and step_function is None:
        _fail("slgcm-export", ConfigError("expected --data DIR (a dataset to export activations over) or "
                                          "--step-function OUT.pt, got neither"))
    try:
        if step_function is not None:
            print(write_step_function(ckpt, step_function, untrained_network=untrained_network))
        if data is None:
            return
        with _warning_lines("slgcm-export"):
            path = export_activations(ckpt, data, out, split=split, batch_size=batch_size,
                                      max_trajectories=max_trajectories, target_null=target_null,
                                      null_seed=null_seed, verify=verify, lstm_cell=lstm_cell,
                                      window_steps=window_steps, untrained_network=untrained_network,
                                      allow_outside=allow_outside)
    except (SlgcmError, OSError) as exc:
        _fail("slgcm-export", exc, out if data is not None else step_function)
    print(path)


@eval_app.command(epilog=EXIT_STATUS)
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
    verify: Annotated[bool, VERIFY] = True,
    allow_outside: Annotated[bool, ALLOW_OUTSIDE] = False,
) -> None:
    """Path-integration accuracy: decoding error versus time step (a table and a plot), and the training curves."""
    from slgcm.outputs.curves import metrics_beside, plot_training_curves, read_metrics
    from slgcm.outputs.evaluate import evaluate as run_eval
    from slgcm.outputs.evaluate import plot_errors, write_table

    try:
        if out.exists() and not out.is_dir():
            raise ConfigError(f"expected --out to be a directory, got {out} which is a file")
        with _warning_lines("slgcm-eval"):
            result = run_eval(ckpt, data, split=split, batch_size=batch_size, max_trajectories=max_trajectories,
                              verify=verify, allow_outside=allow_outside)
        out.mkdir(parents=True, exist_ok=True)
        table = write_table(result, out / "decoding_error.csv")
        plot = plot_errors(result, out / "decoding_error.png")
        log = metrics or metrics_beside(ckpt)
        curves = plot_training_curves(read_metrics(log), out / "training_curves.png") if log else None
    except (SlgcmError, OSError) as exc:
        _fail("slgcm-eval", exc, out)
    T = len(result.pos_err_cm)
    print(f"{'step':>6} {'pos_err_cm':>11} {'hd_err_deg':>11}")
    for t in sorted({0, *range(9, T, max(1, T // 10)), T - 1}):
        print(f"{t:>6} {result.pos_err_cm[t]:>11.2f} {result.hd_err_deg[t]:>11.2f}")
    for k, v in result.summary().items():
        print(f"{k}: {v:.2f}")
    print(f"table: {table}" + (f"  plot: {plot}" if plot else "  (install matplotlib for the plot)"))
    if curves:
        print(f"training curves: {curves}")


def _stop_on_signals(prog: str) -> None:
    """SIGINT and SIGTERM unwind the program (so writers remove their temporaries) after one line on stderr."""

    def handler(signum, frame):
        print(f"{prog}: interrupted by {signal.Signals(signum).name}; no file was left half-written; rerun the "
              "same command", file=sys.stderr)
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)


def run_app(app: typer.Typer, prog: str) -> None:
    """Run a typer app with the signal handling above; no writer outlives it unfinished."""
    from slgcm.outputs.writers import abort_open_writers

    _stop_on_signals(prog)
    try:
        app(prog_name=prog)
    finally:
        abort_open_writers()


def export_main() -> None:
    """Entry point of ``slgcm-export``."""
    run_app(export_app, "slgcm-export")


def eval_main() -> None:
    """Entry point of ``slgcm-eval``."""
    run_app(eval_app, "slgcm-eval")
