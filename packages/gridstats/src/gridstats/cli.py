"""The ``gridstats`` command: score, plot and report an activations file."""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Annotated, TextIO

import typer

from ._options import FIG_DIR, FILE_ARG, TOP, CliError, MapOptions, NullOptions, with_option_groups

if TYPE_CHECKING:
    import pyarrow as pa
    from rich.progress import Progress, TaskID

    from .activations import ActivationsData
    from .settings import ScoreSettings

EXIT_STATUS = (
    "Exit status: 0 ok; 1 runtime failure (disk full, unwritable folder, out of memory; an earlier output of "
    "the same name is left as it was); 2 invalid input (a bad option value, or a missing, damaged or malformed "
    "file); 3 internal error (a bug: GRIDSTATS_DEBUG=1 shows the traceback); 130/143 interrupted (Ctrl-C/SIGTERM). "
    "Every error is one line on stderr."
)

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    help="Spatial-tuning scores (gridness, border, head direction, spatial information) of an activations "
    "file (.npz, .h5, .parquet or .npy with keys activations, positions, headings; see docs/gridstats.md).",
    epilog=EXIT_STATUS,
)

def _say(msg: str) -> None:
    # One line, always: some library messages (h5py's) span several.
    print("gridstats: " + " ".join(str(msg).split()), file=sys.stderr)


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: TextIO | None = None, line: str | None = None) -> None:  # fmt: skip
    _say(f"warning: {message}")


def _check_table_out(out: Path) -> None:
    from ._files import check_output_folder, what_is_there

    if out.suffix.lower() not in (".parquet", ".csv"):
        raise CliError(f"expected --out ending in .parquet or .csv, got {out.name!r}")
    there = what_is_there(out)
    if there not in (None, "no file"):
        raise CliError(f"expected --out to name a table file, got {there} at {out}; "
                       f"name a file, e.g. {out / 'scores.parquet'}")  # fmt: skip
    check_output_folder(out.parent, f"an existing directory for {out}")


def _make_out_dir(out: Path) -> None:
    """Create the --out directory of plot and report, or say what stands in its way (before any work)."""
    from ._atomic import output_error
    from ._files import blocking_parent, what_is_there

    there = what_is_there(out)
    if there == "a directory":
        return
    if there != "no file":
        raise CliError(f"expected --out to be a directory, got {there or 'a file'} at {out}; "
                       "choose another name or move it away")  # fmt: skip
    blocked = blocking_parent(out)
    if blocked is not None:
        raise CliError(f"expected --out to be a directory, got {blocked[1]} at {blocked[0]}, where a directory "
                       "should be; choose another place")  # fmt: skip
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(exc, out, action="create the directory") from None


def _check_figures(extras: list[Path]) -> None:
    from ._files import check_input_file

    for f in extras:
        check_input_file(f, "--figure to name an existing .png file")
        if f.suffix.lower() != ".png":
            raise CliError(f"expected --figure to name an existing .png file, got {str(f)!r}")
        with open(f, "rb") as fh:
            head = fh.read(8)
        if head != b"\x89PNG\r\n\x1a\n":
            raise CliError(f"expected --figure to name a PNG image, got {f} starting {head!r}; export it as PNG")


def _progress() -> Progress:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                    transient=True, disable=not sys.stderr.isatty())  # fmt: skip


def _load_and_score(
    file: Path, maps: MapOptions, nulls: NullOptions | None = None, *, progress: Progress | None = None
) -> tuple[ActivationsData, ScoreSettings, pa.Table]:
    """Read ``file``, score it with these options against the nulls: ``(data, settings, table)``."""
    from .io import read_activations
    from .shuffle import merge_null_thresholds, null_thresholds, shuffle_thresholds
    from .table import score

    def step(task: TaskID | None, text: str) -> None:
        if progress is not None and task is not None:
            progress.update(task, description=text)
            progress.advance(task)

    paths = list((nulls.null if nulls else None) or [])  # the repeatable --null: a list of paths, or None
    shuffles = nulls.shuffles if nulls else 0
    task = progress.add_task("reading", total=3 + len(paths) + (shuffles > 0)) if progress else None
    data = read_activations(file, extent=maps.parsed_extent(), key=maps.key)
    if data["extent"] is None:
        from ._binning import default_extent

        data["extent"] = default_extent(data["positions"])
    # The file's geometry (when it has one) makes bins outside the free area NaN and puts the border score's
    # walls where they are; null files are scored with it too, so that their bars judge the same maps.
    settings = maps.settings(data["extent"], data["geometry"])
    null_thr = None
    for path in paths:
        step(task, f"scoring null file {Path(path).name}")
        nd = read_activations(path, extent=data["extent"], key=maps.key)
        thr = null_thresholds(score(nd["positions"], nd["headings"], nd["activations"], settings=settings))
        null_thr = thr if null_thr is None else merge_null_thresholds(null_thr, thr)
    shuf = None
    if nulls is not None and shuffles > 0:
        step(task, f"{shuffles} shuffles")
        sub = progress.add_task("shuffles", total=shuffles) if progress else None
        shuf = shuffle_thresholds(
            data["positions"], data["headings"], data["activations"], n_shuffles=shuffles, seed=nulls.seed,
            settings=settings, progress=(lambda i, n: progress.update(sub, completed=i)) if progress and sub is not None else None,
        )  # fmt: skip
    step(task, "scoring")
    source = {"key": maps.key, "file": str(file), "null_file": " and ".join(map(str, paths)) or None,
              "null_files": [str(p) for p in paths], "config": data["config"]}
    table = score(data["positions"], data["headings"], data["activations"], null=null_thr, shuffle=shuf,
                  source=source, settings=settings)  # fmt: skip
    step(task, "done")
    return data, settings, table


def _guard(fn: Callable[[], None]) -> None:
    """Run a command body; turn each expected failure into one line on stderr and its exit status.

    2 for invalid input (an option value, a file), 1 for a runtime failure (a write, memory), 130 for
    Ctrl-C (temporary files are gone by then: the writers remove theirs on the way out).
    """
    from ._validation import GridstatsInputError

    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        try:
            return fn()
        except (GridstatsInputError, CliError, ValueError) as exc:
            _say(f"error: {exc}")
            raise typer.Exit(2) from None
        except OSError as exc:  # the readers turn theirs into GridstatsInputError: what is left is output
            _say(f"error: {exc}")
            raise typer.Exit(1) from None
        except MemoryError:
            _say("error: out of memory; use fewer --bins, --hd-bins or --shuffles, score fewer units at a "
                 "time, or use float32 activations")  # fmt: skip
            raise typer.Exit(1) from None
        except KeyboardInterrupt as exc:
            _say("error: interrupted; no output was left half-written")
            raise typer.Exit(143 if isinstance(exc, _Terminated) else 130) from None
        except Exception as exc:  # a bug, not bad input: still one line, with a way to get the traceback
            if os.environ.get("GRIDSTATS_DEBUG"):
                raise
            _say(f"error: internal {type(exc).__name__}: {exc} (rerun with GRIDSTATS_DEBUG=1 for the traceback)")
            raise typer.Exit(3) from None


@app.command("score", epilog=EXIT_STATUS)
@with_option_groups
def score_cmd(
    file: Annotated[Path, FILE_ARG],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output table: .parquet (keeps metadata) or .csv.")],
    maps: MapOptions,
    nulls: NullOptions,
) -> None:
    """Score every unit and write one row per unit, with its class (grid, border, head-direction, none)."""

    def body() -> None:
        from .io import write_table

        maps.check()
        _check_table_out(out)
        with _progress() as p:
            _, _, table = _load_and_score(file, maps, nulls, progress=p)
        write_table(table, out)
        classes = table["class"].to_pylist()
        summary = ", ".join(f"{c}: {classes.count(c)}" for c in ("grid", "border", "head-direction", "none"))
        print(f"wrote {out} ({table.num_rows} units; {summary})")

    _guard(body)


@app.command("plot", epilog=EXIT_STATUS)
@with_option_groups
def plot_cmd(file: Annotated[Path, FILE_ARG], out: Path = FIG_DIR, top: int = TOP, *, maps: MapOptions) -> None:
    """Rate maps and autocorrelograms of the top units by gridness, border maps and polar HD plots."""

    def body() -> None:
        from .report import make_figures

        maps.check()
        _make_out_dir(out)
        with _progress() as p:
            data, settings, table = _load_and_score(file, maps, progress=p)
        figs = make_figures(data, table, top=top, out_dir=out, settings=settings)
        if not figs:
            raise CliError("nothing to plot: no unit has a finite gridness, border score or head-direction "
                           "tuning (are the activations all NaN or constant?)")  # fmt: skip
        for paths in figs.values():
            print("wrote " + ", ".join(str(x) for x in paths))

    _guard(body)


@app.command("report", epilog=EXIT_STATUS)
@with_option_groups
def report_cmd(
    file: Annotated[Path, FILE_ARG],
    out: Annotated[Path, typer.Option("--out", "-o", help="Directory for report.html, scores.parquet, figures.")],
    top: int = TOP,
    *,
    maps: MapOptions,
    nulls: NullOptions,
    figure: Annotated[
        list[Path] | None,
        typer.Option("--figure", help="A PNG made elsewhere (training curves, decoding error) to embed; repeatable."),
    ] = None,
) -> None:
    """A self-contained HTML page: the headline numbers, class counts, every figure and the score table.

    Also writes scores.parquet, summary.json and headline.txt (top gridness, units above the null threshold and
    their spacing, and the median position decoding error when the file has decoded_positions), and prints the
    headline.
    """

    def body() -> None:
        import json

        from .io import write_table
        from .report import make_figures, write_report
        from .summary import format_headline, headline

        extras = list(figure or [])
        maps.check()
        _check_figures(extras)
        _make_out_dir(out)
        with _progress() as p:
            data, settings, table = _load_and_score(file, maps, nulls, progress=p)
        write_table(table, out / "scores.parquet")
        figs = make_figures(data, table, top=top, out_dir=out, settings=settings)
        (x0, x1), (y0, y1) = json.loads(table.schema.metadata[b"gridstats"])["config"]["extent"]
        summary = headline(table, side_m=min(x1 - x0, y1 - y0), decoded_positions=data["decoded_positions"],
                           positions=data["positions"])  # fmt: skip
        path = write_report(data, table, figs, out, summary=summary, extra_figures=extras)
        print(format_headline(summary))
        print(f"report: {path}")

    _guard(body)


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is (as Ctrl-C is), so that writers remove their temporaries."""


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise _Terminated()


def main() -> None:
    """Console-script entry point: usage errors, too, are one line on stderr (exit status 2)."""
    import signal

    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        rv = app(standalone_mode=False)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt) as exc:
        _say("error: interrupted")
        sys.exit(143 if isinstance(exc, _Terminated) or isinstance(exc.__context__, _Terminated) else 130)

    except typer.TyperException as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            app(["--help"])
        msg = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        _say(f"error: {msg} (see gridstats --help)")
        sys.exit(2)
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
