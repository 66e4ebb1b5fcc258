"""``num_envs`` cars as a ``gymnasium.vector.VectorEnv`` over the Rust :class:`admpcc.BatchSim`.

Every car is a :class:`admpcc.gym.RaceEnv` of the same settings: the same spaces, reward,
termination and options, and car ``i`` of ``reset(seed=s)`` draws what ``RaceEnv`` draws after
``reset(seed=s + i)`` (as ``gymnasium.vector.SyncVectorEnv`` seeds its environments). One
``step`` advances all cars in one call of the Rust core, which releases the GIL and runs groups
of cars in parallel; observations and rewards are numpy over all cars at once.

Autoreset (``metadata["autoreset_mode"]``): ``SAME_STEP`` (the default) resets a car in the
step that ends its episode, returns the new episode's first observation and puts the last one
in ``info["final_obs"]`` (an object array, None for the other cars) and the last ``info`` in
``info["final_info"]``, each with its ``_``-prefixed mask, as ``SyncVectorEnv`` does;
``NEXT_STEP`` resets it in the following step (its action ignored, reward 0).

``BatchSim`` has no reset of single cars, so a reset rebuilds it from every car's current state
and progress, once per step in which any car resets (the cost grows with ``num_envs``). The rebuild
projects each car onto the centre line again, which moves the other cars' ``theta`` by about
1e-13 m: a car agrees bit for bit with its ``RaceEnv`` until the first reset of any car, and to
rounding after it.
"""

from __future__ import annotations

import numbers

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .._sim import BatchSim
from ..defaults import DT
from ..model import VehicleParams
from .course import load_course, make_surface
from .observation import action_space, advance, observation_space, observe, to_inputs
from .randomize import episode_start
from .render import Renderer
from .settings import RaceSettings, build_settings, parse_options

__all__ = ["RaceVectorEnv"]

MODES = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
"""The autoreset modes :class:`RaceVectorEnv` implements."""


class RaceVectorEnv(VectorEnv):
    """``num_envs`` independent races on one track, stepped together.

    ``RaceVectorEnv(num_envs=1, settings=None, *, render_mode=None, autoreset_mode=SAME_STEP,
    **fields)``; ``settings`` and ``fields`` as :class:`admpcc.gym.RaceEnv`'s. ``autoreset_mode``
    is an ``AutoresetMode`` or its value (``"SameStep"``, ``"NextStep"``).

    ``reset(seed=None, options=None)``: ``seed`` an int (car ``i`` gets ``seed + i``) or one per
    car; ``options`` as ``RaceEnv``'s, for every car, where ``theta0`` and ``vx0`` may also be
    one value per car. ``step(actions)`` takes actions of shape ``(num_envs, 2)``; the arrays of
    ``info`` (``progress``, ``laps``, ``crashed``, ``time``) have one entry per car.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / DT), "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, settings: RaceSettings | None = None, *, render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP, **fields):
        if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in MODES:
            raise ValueError(f"autoreset_mode must be one of {[m.value for m in MODES]}, got {autoreset_mode!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.settings = s = build_settings(settings, fields)
        self.num_envs, self.render_mode, self.params = int(num_envs), render_mode, VehicleParams()
        self.metadata = {**self.metadata, "render_fps": round(1.0 / s.dt), "autoreset_mode": mode}
        self.course = load_course(s.track, s.scale, s.half_width, "RaceSettings.track")
        self.surface = make_surface(s.surface, self.course, "RaceSettings.surface")
        self.single_observation_space = observation_space(s.preview, self.params)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._preview = np.asarray(s.preview)
        self._renderer = Renderer(s.render_size) if render_mode else None
        self._rngs, self._batch, self._surfaces = None, None, []

    @property
    def _randomised(self) -> bool:
        return bool(self.settings.random_start or self.settings.random_zones)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        n, s = self.num_envs, self.settings
        opts = parse_options(options, n)
        course = (load_course(opts["track"], s.scale, s.half_width, "reset option 'track'")
                  if "track" in opts else self.course)
        given = "surface" in opts
        base = make_surface(opts["surface"] if given else self.surface, course,
                            "reset option 'surface'" if given else "the surface in force")
        seeds = self._seeds(seed)
        if isinstance(seed, numbers.Integral):
            super().reset(seed=int(seed))
        if self._randomised and (seeds is not None or self._rngs is None):
            self._rngs = [seeding.np_random(None if seeds is None else seeds[i])[0] for i in range(n)]
        theta0, vx0 = (opts.get(k, [None] * n) for k in ("theta0", "vx0"))
        theta0, vx0 = ([v] * n if not isinstance(v, list) else v for v in (theta0, vx0))
        starts = [episode_start(self._rng(i), s, course.length, base, theta0[i], vx0[i], given)
                  for i in range(n)]
        states, theta = self._build(course, starts)
        self.course, self.surface, self._surfaces = course, base, [st[2] for st in starts]
        self._states, self._theta = states, theta
        self._progress, self._steps = np.zeros(n), np.zeros(n, dtype=np.int64)
        self._crashed, self._autoreset = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        return observe(course, states, theta, self._preview), self._info()

    @property
    def surfaces(self) -> list:
        """Each car's :class:`admpcc.SurfaceMap` in its current episode (random zones included)."""
        return list(self._surfaces)

    def _seeds(self, seed) -> list[int] | None:
        """One seed per car from ``reset``'s ``seed`` (an int ``s`` gives ``s + i``), or None."""
        n = self.num_envs
        if seed is None:
            return None
        if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        try:
            seeds = [int(v) for v in seed]
        except (TypeError, ValueError):
            raise TypeError(f"seed must be an int, None or {n} ints (one per car), got {seed!r}") from None
        if len(seeds) != n:
            raise ValueError(f"seed must be an int, None or {n} ints (one per car), got {len(seeds)}")
        return seeds

    def _rng(self, i: int):
        return self._rngs[i] if self._rngs is not None else None

    def _build(self, course, starts, rows=None):
        """A new ``BatchSim`` with its cars' states (N, 7) and ``theta`` (N,): every car at its
        start in ``starts`` (``episode_start``'s tuples), or with ``rows`` only those cars
        restarted at ``starts`` and the others where they are."""
        x0 = course.start_states([st[0] for st in starts], [st[1] for st in starts])
        theta0 = np.array([st[0] for st in starts])
        surfaces = [st[2] for st in starts]
        if rows is not None:
            states, theta = self._states.copy(), self._theta.copy()
            states[rows], theta[rows] = x0, theta0
            x0, theta0 = states, theta
            surfaces = list(self._surfaces)
            for i, surface in zip(rows, (st[2] for st in starts)):
                surfaces[i] = surface
        s = self.settings
        # Without random zones every car drives on the one surface in force: pass it once.
        self._batch = BatchSim(course.track, x0, surfaces=surfaces if s.random_zones else surfaces[0], theta0=theta0,
                               dt=s.dt, substeps=s.substeps, half_width=s.half_width)
        if rows is not None:
            self._surfaces = surfaces
        return x0, np.asarray(self._batch.theta)

    def _restart(self, rows: np.ndarray) -> None:
        """Resets the cars in ``rows`` as ``RaceEnv.reset()`` without options would."""
        starts = [episode_start(self._rng(i), self.settings, self.course.length, self.surface) for i in rows]
        self._states, self._theta = self._build(self.course, starts, rows)
        self._progress[rows], self._steps[rows], self._crashed[rows] = 0.0, 0, False

    def step(self, actions):
        if self._batch is None:
            raise RuntimeError("RaceVectorEnv.step() before reset(): call reset() first")
        s, course, n = self.settings, self.course, self.num_envs
        u = to_inputs(actions, (n, 2), self.params)
        next_step = self.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        pending = self._autoreset
        if next_step and pending.any():
            u[pending] = 0.0
        out = self._batch.step(u)
        theta, states, crashed = out["theta"], out["states"], out["crashed"]
        d = advance(self._theta, theta, course.length)
        self._theta, self._states, self._crashed = theta, states, crashed
        self._progress = self._progress + d
        self._steps = self._steps + 1
        reward = d - s.crash_penalty * crashed
        terminated = crashed | (self._progress >= s.laps * course.length)
        truncated = self._steps >= s.max_steps
        obs = observe(course, states, theta, self._preview)
        info = self._info()
        rows = np.flatnonzero(pending) if next_step else np.flatnonzero(terminated | truncated)
        if rows.size and not next_step:
            done = np.zeros(n, dtype=bool)
            done[rows] = True
            final_obs = np.full(n, None, dtype=object)
            for i in rows:
                final_obs[i] = obs[i].copy()
            info["final_obs"], info["_final_obs"] = final_obs, done
            info["final_info"], info["_final_info"] = self._info(mask=done), done
        if rows.size:
            self._restart(rows)
            obs[rows] = observe(course, self._states[rows], self._theta[rows], self._preview)
            for key in ("progress", "laps", "crashed", "time"):
                info[key][rows] = 0
            if next_step:
                reward[rows], terminated[rows], truncated[rows] = 0.0, False, False
        if next_step:
            self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info

    def _info(self, mask: np.ndarray | None = None) -> dict:
        """Per-car arrays of ``progress``, ``laps``, ``crashed`` and ``time``, each with its mask
        (``mask``, default every car), as ``gymnasium`` batches the infos of sub-environments."""
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else mask
        laps = np.maximum(np.floor_divide(self._progress, self.course.length), 0.0).astype(np.int64)
        values = {"progress": self._progress.copy(), "laps": laps, "crashed": np.array(self._crashed, dtype=bool),
                  "time": self._steps * self.settings.dt}
        info = {}
        for key, value in values.items():
            info[key], info[f"_{key}"] = value, mask
        return info

    def render(self):
        """One RGB frame (height, width, 3) of every car on the track, or None without
        render_mode; the track shows the surface in force before any randomisation."""
        if self.render_mode is None:
            return None
        if self._batch is None:
            raise RuntimeError("RaceVectorEnv.render() before reset(): call reset() first")
        caption = (f"{self.num_envs} cars, mean progress {self._progress.mean():.1f} m, "
                   f"{int(self._crashed.sum())} crashed")
        return self._renderer.frame(self.course, self.surface, self._states, self._crashed, caption)

    def close_extras(self, **kwargs):
        if self._renderer is not None:
            self._renderer.close()
