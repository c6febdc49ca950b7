"""The options of the ``gridstats`` command, each declared once, and the groups that commands share.

A command takes a group as one parameter (``maps: MapOptions``); :func:`with_option_groups` shows typer the
group's options in its place, so ``--help`` lists them where the command puts the group.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from .settings import ScoreSettings

__all__ = ["CliError", "MapOptions", "NullOptions", "with_option_groups", "FILE_ARG", "TOP", "FIG_DIR"]


class CliError(Exception):
    """An invalid option value (exit status 2)."""


FILE_ARG = typer.Argument(help="Activations file: .npz, .h5/.hdf5, .parquet, or .npy (+ <stem>.positions.npy).")
EXTENT = typer.Option(
    None, "--extent", metavar="XMIN,XMAX,YMIN,YMAX",
    help="Arena in metres. Default: the file's 'extent' key, else the positions' min and max.",
)  # fmt: skip
KEY = typer.Option(
    "activations", "--key", metavar="NAME",
    help="The file's array to score: any per-trajectory (N, T, K) array matching 'positions', e.g. 'lstm' (the "
    "LSTM hidden state) or 'lstm_cell'. Recorded in the table's metadata (source.key). Null files are read "
    "with the same key.",
)  # fmt: skip
BINS = typer.Option(32, "--bins", min=2, help="Spatial bins per side.")
SIGMA = typer.Option(0.0, "--sigma", min=0.0, help="NaN-aware Gaussian smoothing of the rate maps, in bins.")
HD_BINS = typer.Option(36, "--hd-bins", min=4, help="Head-direction bins over 360 degrees.")
NAN_MODE = typer.Option("exclude", "--nan-mode", help="SAC: 'exclude' unvisited bins, or 'zero' (DeepMind).")
NULL = typer.Option(
    None, "--null", help="Null activations file (e.g. the untrained network): units must also beat its 95th "
    "percentile. Repeatable: units must beat every null's.",
)
# The cap is far above any useful count (each shuffle costs a full scoring pass) and keeps a typo such as
# 1e20 a usage error instead of a failed allocation.
SHUFFLES = typer.Option(0, "--shuffles", min=0, max=100_000,
                        help="Circular-shift shuffles for per-unit 95th/99th percentiles.")
SEED = typer.Option(0, "--seed", min=0, help="Seed of the shuffles (recorded in the table's metadata).")
TOP = typer.Option(16, "--top", min=1, help="Units per figure.")
FIG_DIR = typer.Option(Path("figs"), "--out", "-o", help="Directory for the PNG and PDF figures.")


def _option(option: Any) -> Any:
    """A field of an option group: its typer option, as every command that takes the group lists it."""
    return dataclasses.field(metadata={"option": option})


@dataclasses.dataclass(frozen=True)
class MapOptions:
    """The options of the rate maps, head-direction tuning and SACs, as given: every command takes them."""

    extent: str | None = _option(EXTENT)
    bins: int = _option(BINS)
    sigma: float = _option(SIGMA)
    hd_bins: int = _option(HD_BINS)
    nan_mode: str = _option(NAN_MODE)
    key: str = _option(KEY)

    def check(self) -> None:
        """The checks typer does not make, named by option (before any file is read)."""
        if self.nan_mode not in ("exclude", "zero"):
            raise CliError(f"expected --nan-mode 'exclude' or 'zero', got {self.nan_mode!r}")
        if not math.isfinite(self.sigma):
            raise CliError(f"expected --sigma to be a finite number of bins >= 0, got {self.sigma!r}")
        if not self.key.strip():
            raise CliError("expected --key to name an array of the file, got an empty name")

    def parsed_extent(self) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """--extent XMIN,XMAX,YMIN,YMAX as ((xmin, xmax), (ymin, ymax)) metres (checked later, with the file), or None."""
        text = self.extent
        if text is None:
            return None
        try:
            v = [float(x) for x in text.split(",")]
        except ValueError:
            v = []
        if len(v) != 4:
            raise CliError(f"expected --extent XMIN,XMAX,YMIN,YMAX in metres, got {text!r}")
        return ((v[0], v[1]), (v[2], v[3]))

    def settings(self, extent: Any, geometry: Any = None) -> ScoreSettings:
        """The settings of these options over ``extent`` (--extent, or the file's) and the file's ``geometry``."""
        return ScoreSettings(bins=self.bins, extent=extent, sigma=self.sigma, hd_bins=self.hd_bins,
                             nan_mode=self.nan_mode, geometry=geometry)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class NullOptions:
    """The nulls that the scores must beat: --null files and --shuffles (score and report)."""

    null: list[Path] | None = _option(NULL)
    shuffles: int = _option(SHUFFLES)
    seed: int = _option(SEED)


def with_option_groups(fn: Callable[..., None]) -> Callable[..., None]:
    """Let a command take an option group (``maps: MapOptions``) as one parameter.

    typer sees the group's options in its place, in the group's order, each declared once here; the command
    gets them back as one group object.
    """
    sig = inspect.signature(fn, eval_str=True)
    params: list[inspect.Parameter] = []
    groups: dict[str, Any] = {}
    for p in sig.parameters.values():
        if dataclasses.is_dataclass(p.annotation):
            groups[p.name] = p.annotation
            hints = typing.get_type_hints(p.annotation)
            params += [inspect.Parameter(f.name, p.kind, default=f.metadata["option"], annotation=hints[f.name])
                       for f in dataclasses.fields(p.annotation)]  # fmt: skip
        else:
            params.append(p)

    @functools.wraps(fn)
    def command(**kw: Any) -> None:
        for name, group in groups.items():
            kw[name] = group(**{f.name: kw.pop(f.name) for f in dataclasses.fields(group)})
        fn(**kw)

    command.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]  # read by typer via inspect
    command.__annotations__ = {p.name: p.annotation for p in params}
    return command
