"""A map of the road's peak friction over the lap, learned from the MHE while driving.

The MHE (:mod:`admpcc.estimation`) sees the peak friction only where the tyres work near their
peak (SPEC §4's identifiability); elsewhere its prior holds the estimate, which says nothing about
the road. The map therefore takes a sample only where a tyre works at ``utilisation`` or more of
the estimate's peak, at the car's ``theta``, into cells of ``cell_m`` metres. A cell keeps a
weighted mean and variance of its samples; every weight decays with the half life
``half_life_s`` (grip changes over a race), so old samples fade and a dried patch is forgotten.

What the map tells a controller is a *cautious* value per position: the cell's mean less
``margin`` times the standard error of that mean (the samples' spread, at least ``noise``),
the lowest such value within ``spread_m`` either side (the MHE's window lags the car by a few
metres, and a zone is best braked for before it starts), and no value (``inf``) where no cell
nearby holds ``min_weight`` worth of samples: an unvisited or long-forgotten stretch says nothing.

Beside the estimate, each cell keeps the grip *verified* there: the largest lateral force per load
that the car was seen to produce in it (:func:`admpcc.grip.verified.produced_friction`, less
``verify_margin``), which the road must have had whatever the MHE thinks: the largest proven in
the last ``verified_life_s`` (a patch may turn wet); where none is, what is known is ``mu_floor``,
the lowest grip the operator expects on the track.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import settings as check
from ..defaults import CAUTION, CAUTIONS, GRIP, GRIPS


@dataclass(frozen=True)
class GripSettings:
    """Whether an adaptive controller plans with a friction map, how :class:`GripMap` learns and
    what it tells."""

    mode: str = GRIP
    """``"map"``: the adaptive controllers (``a-mpcc``, ``ad-mpcc``) plan each stage with the map
    (:class:`admpcc.grip.GripBelief`); ``"none"``: with the MHE's current estimate alone (the
    paper's controller, which ``admpcc reproduce`` races). Default and why:
    :data:`admpcc.defaults.GRIP`."""
    cell_m: float = 5.0
    """Cell length along the centre line, m: about a car length, under the shortest zone."""
    utilisation: float = 0.8
    """A sample counts when a tyre works at this share of the estimate's peak friction or more
    (SPEC §4: below it the estimate is the prior's, not the road's)."""
    half_life_s: float = 300.0
    """Half life of a sample's weight, s (about 5 laps of the paper's track): grip that changes
    over a race is relearned, a map of the last laps still holds."""
    min_weight: float = 3.0
    """Weight (samples, after decay) a cell needs before it gives a value: a single control period
    at the peak is often the MHE still settling."""
    noise: float = 0.05
    """Floor of a sample's standard deviation (peak friction), the MHE's error at the peak."""
    margin: float = 1.0
    """Cautious value = mean - ``margin`` x standard error of the mean."""
    spread_m: float = 10.0
    """The cautious value at ``theta`` is the lowest within this distance either side, m."""
    tolerance: float = 0.05
    """A controller lowers a stage to the map's value only where that is below its current
    estimate by more than this (the MHE's own error at the peak): where the map agrees with the
    estimate within its error, the estimate stands, so a dry lap costs nothing."""

    mu_floor: float = 0.5
    """The lowest peak friction the operator expects anywhere on this track: what is known where
    nothing is verified (below every seeded layout's zones, 0.55-0.9)."""
    verified_life_s: float = 300.0
    """A cell's verified value is the largest proven in the last this many seconds (the half life
    of the estimate's samples): grip proven five laps ago and not since may be gone."""
    caution: str = CAUTION
    """``"build-up"``: plan no grip beyond what is verified plus ``build_up``
    (:class:`admpcc.grip.GripBelief`); ``"none"``: the MHE's estimate wherever the map is not
    lower (:data:`admpcc.defaults.CAUTIONS`). Default and why: :data:`admpcc.defaults.CAUTION`."""
    build_up: float = 0.1
    """With ``caution = "build-up"``: how much more grip than verified a stage may use, per
    pass (the car uses at most ``profile_factor`` of what it plans, the envelope's share, so a
    stage is planned with ``max(mu_floor, verified + build_up) / profile_factor`` at most)."""
    verify_margin: float = 0.02
    """Taken off each proven value: the trapezoid's error in the period's mean acceleration
    (:mod:`admpcc.grip.verified`), a few hundredths at the limit."""

    def __post_init__(self):
        check.check_fields(self, {
            "mode": check.one_of(*GRIPS), "cell_m": check.positive, "utilisation": check.non_negative,
            "half_life_s": check.positive, "min_weight": check.non_negative, "noise": check.positive,
            "margin": check.non_negative, "spread_m": check.non_negative, "tolerance": check.non_negative,
            "mu_floor": check.friction, "verified_life_s": check.positive, "verify_margin": check.non_negative,
            "caution": check.one_of(*CAUTIONS), "build_up": check.positive,
        })


class GripMap:
    """Peak friction over one lap of ``length_m`` metres (module docstring); ``update`` once per
    control period, ``cautious(theta)`` when planning."""

    def __init__(self, length_m: float, settings: GripSettings = GripSettings()):
        if not length_m > 0:
            raise ValueError(f"the lap length must be > 0, got {length_m!r}")
        self.length, self.settings = float(length_m), settings
        self.cells = max(1, int(math.ceil(self.length / settings.cell_m)))
        self.version = -1  # changes whenever the cautious values do (reset counts as a change)
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self.weight = np.zeros(self.cells)
        self._sum = np.zeros(self.cells)  # weighted sums of the samples and of their squares
        self._sum2 = np.zeros(self.cells)
        self.time = 0.0
        self.samples = 0
        self._cautious = np.full(self.cells, np.inf)
        # Per cell, the proven values of the last verified_life_s that no later one exceeds, as
        # [time, value] pairs oldest first: the first is the window's largest.
        self._proven: list[list[list[float]]] = [[] for _ in range(self.cells)]
        self.version += 1

    def cell(self, theta) -> np.ndarray:
        """The cell index of each centre-line position ``theta`` (m, any lap)."""
        theta = np.mod(np.asarray(theta, dtype=float), self.length)
        return np.minimum((theta / self.settings.cell_m).astype(int), self.cells - 1)

    def update(self, time: float, theta: float, mu: float, utilisation: float) -> bool:
        """Age the map to ``time`` (s) and, where the estimate is identified (``utilisation`` at
        least the setting's), add the sample ``mu`` (peak friction) at ``theta``; whether it was
        added."""
        dt = float(time) - self.time
        if dt > 0:
            decay = 0.5 ** (dt / self.settings.half_life_s)
            self.weight *= decay
            self._sum *= decay
            self._sum2 *= decay
            self.time = float(time)
        values = (theta, mu, utilisation)
        if not all(math.isfinite(v) for v in values) or utilisation < self.settings.utilisation:
            if dt > 0:
                self._refresh()
            return False
        k = int(self.cell(theta))
        self.weight[k] += 1.0
        self._sum[k] += mu
        self._sum2[k] += mu * mu
        self.samples += 1
        self._refresh()
        return True

    def verify(self, time: float, theta: float, mu: float) -> None:
        """Record that the road at ``theta`` held peak friction ``mu`` at ``time`` (s):
        :func:`admpcc.grip.verified.produced_friction` of a period that began there."""
        mu = float(mu) - self.settings.verify_margin
        if not (math.isfinite(mu) and math.isfinite(theta)) or mu <= 0:
            return
        window = self._proven[int(self.cell(theta))]
        while window and window[-1][1] <= mu:
            window.pop()
        window.append([float(time), mu])
        while window[0][0] < time - self.settings.verified_life_s:
            window.pop(0)

    def verified(self, theta=None, time: float | None = None) -> np.ndarray:
        """The peak friction verified at each ``theta`` (every cell where None) as of ``time``
        (default: the map's), NaN where none holds (module docstring)."""
        now = self.time if time is None else float(time)
        life = self.settings.verified_life_s
        best = np.array([next((v for t, v in w if now - t <= life), np.nan) for w in self._proven])
        return best if theta is None else best[self.cell(theta)]

    def known(self, theta=None, time: float | None = None) -> np.ndarray:
        """What the map can vouch for at each ``theta``: the verified value, else ``mu_floor``."""
        v = self.verified(theta, time)
        return np.where(np.isfinite(v), np.maximum(v, self.settings.mu_floor), self.settings.mu_floor)

    @property
    def mean(self) -> np.ndarray:
        """Each cell's mean sample (NaN where it has none)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.weight > 0, self._sum / self.weight, np.nan)

    @property
    def std(self) -> np.ndarray:
        """Each cell's standard error of the mean (NaN where it has no sample)."""
        mean, s = self.mean, self.settings
        with np.errstate(invalid="ignore", divide="ignore"):
            spread = np.maximum(self._sum2 / self.weight - mean**2, 0.0)
            return np.where(self.weight > 0, np.sqrt((spread + s.noise**2) / self.weight), np.nan)

    def _refresh(self) -> None:
        s = self.settings
        known = self.weight >= max(s.min_weight, 1e-12)
        with np.errstate(invalid="ignore"):
            value = np.where(known, self.mean - s.margin * self.std, np.inf)
        reach = int(math.ceil(s.spread_m / s.cell_m))
        lowest = value.copy()
        for shift in range(1, min(reach, self.cells // 2) + 1):
            lowest = np.minimum(lowest, np.minimum(np.roll(value, shift), np.roll(value, -shift)))
        # To 1e-3, the resolution of the MPCC's envelope: ageing alone then rarely changes them,
        # and a planner may keep what it computed from them while `version` stays.
        lowest = np.round(lowest, 3)
        if not np.array_equal(lowest, self._cautious):
            self._cautious = lowest
            self.version += 1

    def cautious(self, theta) -> np.ndarray:
        """The cautious peak friction at each ``theta`` (``inf`` where the map knows nothing),
        as of the last ``update``."""
        return self._cautious[self.cell(theta)]

    def lowest(self) -> float:
        """The lowest cautious value anywhere on the lap (``inf`` while the map knows nothing)."""
        return float(self._cautious.min())

    # -- persistence --------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """Everything the map is, as JSON-ready lists (the run log's ``/grip`` message)."""
        return {"length_m": self.length, "time_s": self.time, "samples": self.samples,
                "settings": asdict(self.settings), "weight": self.weight.tolist(),
                "sum": self._sum.tolist(), "sum2": self._sum2.tolist(),
                "proven": self._proven}

    @classmethod
    def from_dict(cls, data: dict) -> GripMap:
        """The map :meth:`to_dict` described."""
        out = cls(data["length_m"], check.from_dict(GripSettings, data["settings"]))
        arrays = [np.asarray(data[k], dtype=float) for k in ("weight", "sum", "sum2")]
        if any(a.shape != (out.cells,) for a in arrays):
            raise ValueError(f"a grip map of {out.cells} cells needs arrays of that length")
        out.weight, out._sum, out._sum2 = arrays
        out.time, out.samples = float(data["time_s"]), int(data["samples"])
        if "proven" in data:  # maps logged before the verified grip have none
            if len(data["proven"]) != out.cells:
                raise ValueError(f"a grip map of {out.cells} cells needs arrays of that length")
            out._proven = [[[float(t), float(v)] for t, v in w] for w in data["proven"]]
        out._refresh()
        return out

    def save(self, path) -> Path:
        """Write the map as JSON to ``path``."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict()) + "\n")
        return path

    @classmethod
    def load(cls, path) -> GripMap:
        """The map :meth:`save` wrote to ``path``."""
        return cls.from_dict(json.loads(Path(path).read_text()))
