"""gridstats: fast, NaN-aware spatial-tuning scores for any activations array.

Array functions are batched over units (leading axes broadcast) and take their options keyword-only; the
options that a score table and its nulls share are one :class:`ScoreSettings`.
See ``docs/gridstats.md`` for every definition and convention.
"""

from ._atomic import GridstatsOutputError
from ._validation import GridstatsInputError, GridstatsWarning
from .autocorr import autocorrelograms
from .fields import border_scores, field_labels, spatial_coherence
from .geometry import Geometry, free_mask, parse_geometry, wall_distances
from .gridness import grid_scores, ring_correlations
from .headdirection import hd_scores
from .hexagonality import hexagonality
from .information import spatial_information
from .peaks import sac_peaks
from .ratemaps import ratemaps, smooth_maps
from .settings import ScoreSettings
from .shuffle import merge_null_thresholds, null_thresholds, shuffle_thresholds
from .table import Thresholds, classify, score

__version__ = "0.1.0"

__all__ = [
    "Geometry",
    "GridstatsInputError",
    "GridstatsOutputError",
    "GridstatsWarning",
    "ScoreSettings",
    "Thresholds",
    "autocorrelograms",
    "border_scores",
    "classify",
    "field_labels",
    "free_mask",
    "grid_scores",
    "hd_scores",
    "hexagonality",
    "merge_null_thresholds",
    "null_thresholds",
    "parse_geometry",
    "ratemaps",
    "ring_correlations",
    "sac_peaks",
    "score",
    "shuffle_thresholds",
    "smooth_maps",
    "spatial_coherence",
    "spatial_information",
    "wall_distances",
]
