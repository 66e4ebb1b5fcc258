"""Seeded random layouts of slippery zones on a lap: the robustness variants of
``admpcc reproduce``, the seeded surfaces of ``admpcc sweep --zones-seed`` and the random zones of
the Gymnasium environments all draw them here.

A layout is ``count`` zones (uniform in its range), each of a length uniform in ``length_m``,
placed uniformly on the lap without overlap, at least ``gap_m`` apart and not across the start
line, each with its own peak friction uniform in ``mu``; the rest of the lap keeps the surface's
default friction. Placements that break a rule are drawn again (up to ``tries`` times).
"""

from __future__ import annotations

import numpy as np

ZONE_COUNT = (1, 3)
"""Zones per layout of the reproduction and the sweeps (inclusive range)."""
ZONE_LENGTH_M = (40.0, 120.0)
"""Range of a zone's length, m."""
ZONE_MU = (0.55, 0.95)
"""Range of a zone's peak friction."""
ZONE_GAP_M = 30.0
"""Least distance between two zones, m."""


def zone_layout(length_m: float, rng: np.random.Generator, count=ZONE_COUNT, length_range=ZONE_LENGTH_M,
                mu=ZONE_MU, gap_m: float = ZONE_GAP_M, rounded: bool = True,
                tries: int = 1000) -> tuple[tuple[float, float, float], ...]:
    """One layout (module docstring) on a lap of ``length_m`` metres, as sorted
    ``(start_m, end_m, mu)``; ``rounded``: positions to 0.1 m and frictions to 1e-3 (as tables
    print them). Draws in a fixed order (the count, then per try the lengths, the starts and the
    frictions), so that a seed gives one layout. Raises ValueError when no placement fits."""
    n = int(rng.integers(count[0], count[1] + 1))
    if n == 0:
        return ()
    for _ in range(tries):
        lengths = rng.uniform(*length_range, size=n)
        starts = np.sort(rng.uniform(0.0, length_m - lengths.max(), size=n))
        ends = starts + lengths
        if np.all(starts[1:] >= ends[:-1] + gap_m) and ends[-1] < length_m:
            mus = rng.uniform(*mu, size=n)
            if rounded:
                return tuple((round(float(s), 1), round(float(e), 1), round(float(m), 3))
                             for s, e, m in zip(starts, ends, mus))
            return tuple((float(s), float(e), float(m)) for s, e, m in zip(starts, ends, mus))
    raise ValueError(f"no layout of {n} zones fits a lap of {length_m:.0f} m")
