"""``ScoreSettings``: how rate maps, head-direction tuning and gridness are computed, in one frozen object.

:func:`gridstats.score`, :func:`gridstats.shuffle_thresholds`, :func:`gridstats.ratemaps`, the figures and the
``gridstats`` command all take their binning, smoothing and gridness options from one ``ScoreSettings``; a score
table records it (``dataclasses.asdict``) in its metadata under ``config``, and shuffle thresholds under
``settings``, so that "computed the same way" is one comparison (:meth:`ScoreSettings.differences`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from ._binning import default_extent
from ._validation import Extent, GridstatsInputError, check_bins, check_extent, check_positive
from .geometry import Geometry, parse_geometry

__all__ = ["ScoreSettings", "NanMode"]

NanMode = Literal["exclude", "zero"]

# Fields that count as the same within a relative 1e-12 rather than only when equal, as score() has always
# compared them with the shuffles' settings.
_CLOSE = ("extent", "sigma")


@dataclasses.dataclass(frozen=True, init=False)
class ScoreSettings:
    """The settings a score table and the nulls that judge it must share.

    Every value is checked and normalised when the object is made (``bins=32`` becomes ``(32, 32)``); an
    unknown keyword is a ``TypeError`` (and an unknown key of :meth:`from_dict` a
    :class:`GridstatsInputError`). Change one with ``dataclasses.replace(settings, sigma=1.0)``.

    Attributes
    ----------
    bins : (ny, nx) ints, bins
        Spatial bins along y and x; an int gives square binning. Each at least 2. Default 32.
    extent : ((xmin, xmax), (ymin, ymax)) floats, metres, or None
        Arena covered by the maps, min < max. None (default): the min and max of the finite positions,
        filled in by :meth:`resolve` when the data are scored.
    sigma : float, bins
        Standard deviation of the NaN-aware Gaussian smoothing of the rate maps (:func:`gridstats.smooth_maps`),
        >= 0. Default 0 (none).
    min_occupancy : int, samples
        Bins with fewer samples are unvisited (NaN), >= 1. Default 1.
    hd_bins : int, bins over 360 degrees
        Head-direction bins (:func:`gridstats.hd_scores` needs at least 4). Default 36 (10 degrees).
    nan_mode : {"exclude", "zero"}
        How the autocorrelogram treats unvisited bins (:func:`gridstats.autocorrelograms`). Default "exclude".
    min_max : bool
        Sargolini et al.'s min/max gridness instead of the means (:func:`gridstats.grid_scores`). Default False.
    geometry : Geometry or None
        The arena's walls and free area (:mod:`gridstats.geometry`; a mapping or JSON text is parsed with
        :func:`gridstats.geometry.parse_geometry`). With it, bins outside the free area are NaN in every rate
        map, border scores are measured against its walls, and a None extent means its ``extent_m``. Default
        None: the arena is the rectangle ``extent`` and the walls are the edges of the visited region.
    """

    bins: tuple[int, int]
    extent: Extent | None
    sigma: float
    min_occupancy: int
    hd_bins: int
    nan_mode: NanMode
    min_max: bool
    geometry: Geometry | None

    def __init__(
        self,
        *,
        bins: int | tuple[int, int] = 32,
        extent: ArrayLike | None = None,
        sigma: float = 0.0,
        min_occupancy: int = 1,
        hd_bins: int = 36,
        nan_mode: str = "exclude",
        min_max: bool = False,
        geometry: Geometry | Mapping[str, Any] | str | None = None,
    ) -> None:
        # In the order score() met them before they were gathered here, so that each message is the same.
        values: dict[str, Any] = {"bins": check_bins(bins), "extent": None if extent is None else check_extent(extent)}
        if int(min_occupancy) < 1:
            raise GridstatsInputError(f"expected min_occupancy >= 1 sample, got {min_occupancy!r}")
        values["sigma"] = check_positive(sigma, name="sigma", allow_zero=True)
        if nan_mode not in ("exclude", "zero"):
            raise GridstatsInputError(f"expected nan_mode 'exclude' or 'zero', got {nan_mode!r}")
        values.update(min_occupancy=int(min_occupancy), hd_bins=int(hd_bins), nan_mode=nan_mode, min_max=bool(min_max))
        values["geometry"] = None if geometry is None else parse_geometry(geometry)
        for name, value in values.items():
            object.__setattr__(self, name, value)  # frozen: the one place the fields are set

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ScoreSettings:
        """Settings from a mapping such as :meth:`to_dict` gives (missing keys take their defaults).

        Raises
        ------
        GridstatsInputError
            A key that is not a field (a misspelt or foreign setting), or an invalid value.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise GridstatsInputError(f"expected settings among {sorted(names)}, got unknown keys {unknown}")
        return cls(**d)

    @classmethod
    def from_keywords(cls, settings: ScoreSettings | None, **keywords: Any) -> ScoreSettings:
        """``settings``, or when it is None the settings that the keyword arguments of a function give.

        The public functions take either ``settings=`` or the separate keywords (``bins=``, ``sigma=``, ...);
        a keyword other than its default beside ``settings`` is an error, not silently one or the other.
        """
        given = cls(**keywords)
        if settings is None:
            return given
        if not isinstance(settings, ScoreSettings):
            raise GridstatsInputError(f"expected settings to be a gridstats.ScoreSettings, got {type(settings).__name__}")
        default = cls()
        both = [k for k in keywords if getattr(given, k) != getattr(default, k)]
        if both:
            raise GridstatsInputError(f"expected either settings= or the keywords {both}, got both; "
                                      "put the values in the settings (dataclasses.replace)")  # fmt: skip
        return settings

    def extent_of(self, positions: ArrayLike) -> Extent:
        """The extent of maps of ``positions``: this one; when it is None, the geometry's ``extent_m``, else the
        positions' min and max."""
        if self.extent is not None:
            return self.extent
        return self.geometry.extent_m if self.geometry is not None else default_extent(positions)

    def resolve(self, positions: ArrayLike) -> ScoreSettings:
        """These settings with the extent filled in (:meth:`extent_of`) when it is None."""
        if self.extent is not None:
            return self
        return dataclasses.replace(self, extent=self.extent_of(positions))

    def to_dict(self) -> dict[str, Any]:
        """``dataclasses.asdict`` as JSON values (pairs as lists): the ``config`` of a table's metadata.

        ``geometry`` (the whole block) is there only when there is one, so that settings without a geometry
        are recorded as they were before it existed.
        """
        d = _lists(dataclasses.asdict(self))
        if d["geometry"] is None:
            del d["geometry"]
        return d

    def differences(self, recorded: Mapping[str, Any]) -> list[str]:
        """Each setting in which ``recorded`` (a :meth:`to_dict`, e.g. shuffle thresholds' ``settings``) differs.

        Extent and sigma count as the same within a relative 1e-12, the geometry only when equal (and named by
        its shape). Returns ``"<key> <recorded> (shuffles) vs <own>"`` per difference, in field order; empty when
        the settings are the same.
        """
        diff = []
        for k, v in self.to_dict().items():
            if k == "geometry":
                continue
            t = recorded.get(k)
            if k in _CLOSE and t is not None:
                same = np.allclose(np.asarray(t, dtype=np.float64), np.asarray(v, dtype=np.float64), rtol=1e-12, atol=0)
            else:
                same = t == v
            if not same:
                diff.append(f"{k} {t!r} (shuffles) vs {v!r}")
        mine, theirs = self.geometry, recorded.get("geometry")
        if (None if mine is None else mine.to_dict()) != theirs:
            # The polygons are too long for a message: name each side's shape.
            shape = theirs.get("shape", "?") if isinstance(theirs, Mapping) else theirs
            diff.append(f"geometry {shape!r} (shuffles) vs {None if mine is None else mine.shape!r}")
        return diff


def _lists(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _lists(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_lists(v) for v in x]
    return x
