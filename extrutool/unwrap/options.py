"""How xatlas charts and packs, with its defaults: light to import (the CLI builds its flags from it)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from extrutool.core.errors import UsageError

DEFAULT_RESOLUTION = 1024  # atlas texels along a side (xatlas packs into this)
DEFAULT_PADDING = 4  # texels between charts: room for a distance map's blur and bilinear reads
DEFAULT_TIME_LIMIT_S = 60.0
MAX_RESOLUTION = 16384


@dataclass(frozen=True)
class UnwrapOptions:
    """How xatlas charts and packs: atlas ``resolution`` (texels per side), ``padding`` between
    charts (texels), ``texels_per_unit`` (0: chosen to fill the resolution), and the guard."""

    resolution: int = DEFAULT_RESOLUTION
    padding: int = DEFAULT_PADDING
    texels_per_unit: float = 0.0
    replace: bool = False  # write the atlas as TEXCOORD_0 instead of adding a set
    time_limit_s: float = DEFAULT_TIME_LIMIT_S

    def __post_init__(self) -> None:
        if not 1 <= self.resolution <= MAX_RESOLUTION:
            raise UsageError(f"atlas resolution must be 1 to {MAX_RESOLUTION} texels, got {self.resolution}")
        if not 0 <= self.padding <= self.resolution // 4:
            raise UsageError(f"padding must be 0 to a quarter of the resolution, got {self.padding}")
        if not (math.isfinite(self.texels_per_unit) and self.texels_per_unit >= 0):
            raise UsageError(f"texels per unit must be zero (automatic) or positive, got {self.texels_per_unit}")
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise UsageError(f"time limit must be a positive number of seconds, got {self.time_limit_s}")
