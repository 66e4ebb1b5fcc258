"""One car on a circuit as a ``gymnasium.Env`` over the Rust simulator :class:`admpcc.Sim`.

Spaces, reward and observation are :mod:`admpcc.gym.observation`'s; the task (track, surface,
start, laps, time limit, randomisation) is :class:`admpcc.gym.RaceSettings`. One step is one
control period ``dt`` of the plant (``substeps`` RK4 sub-steps with the input held).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .._sim import Sim
from ..defaults import DT
from ..model import VehicleParams
from .course import load_course, make_surface
from .observation import action_space, advance, observation_space, observe, to_inputs
from .randomize import episode_start
from .render import Renderer
from .settings import RaceSettings, build_settings, parse_options

__all__ = ["RaceEnv"]


class RaceEnv(gym.Env):
    """A race of one car: drive ``laps`` laps of the track without leaving it.

    ``RaceEnv(render_mode=None, settings=None, **fields)``: ``settings`` is a
    :class:`RaceSettings` (default: its defaults) and ``fields`` replace its fields, so
    ``gymnasium.make("admpcc/Race-v0", laps=2)`` works. ``render_mode`` is None or
    ``"rgb_array"``.

    ``reset(seed=None, options=None)``: ``options`` may hold ``track`` (a name, CSV path or
    :class:`admpcc.Track`) and ``surface`` (a peak friction or :class:`admpcc.SurfaceMap`), which
    stay in force for later episodes, and ``theta0`` (m) and ``vx0`` (m/s) for this episode only.
    The seed drives the settings' randomisation of the start and of the surface zones.

    ``step(action)`` returns the observation, the reward (the progress along the centre line,
    m, minus ``crash_penalty`` in the step that leaves the track), ``terminated`` (a crash, or
    ``laps`` laps driven), ``truncated`` (``time_limit`` reached) and ``info``: ``progress`` (m
    since the start), ``laps`` (completed), ``crashed`` and ``time`` (s).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / DT)}

    def __init__(self, render_mode: str | None = None, settings: RaceSettings | None = None, **fields):
        self.settings = build_settings(settings, fields)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.params = VehicleParams()
        s = self.settings
        self.metadata = {**self.metadata, "render_fps": round(1.0 / s.dt)}
        self.course = load_course(s.track, s.scale, s.half_width, "RaceSettings.track")
        self.surface = make_surface(s.surface, self.course, "RaceSettings.surface")
        self.observation_space = observation_space(s.preview, self.params)
        self.action_space = action_space()
        self._preview = np.asarray(s.preview)
        self._renderer = Renderer(s.render_size) if render_mode else None
        self._sim, self._episode_surface = None, None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        s, opts = self.settings, parse_options(options)
        super().reset(seed=seed)
        course = (load_course(opts["track"], s.scale, s.half_width, "reset option 'track'")
                  if "track" in opts else self.course)
        given = "surface" in opts
        base = make_surface(opts["surface"] if given else self.surface, course,
                            "reset option 'surface'" if given else "the surface in force")
        randomised = s.random_start or s.random_zones
        theta0, vx0, surface = episode_start(self.np_random if randomised else None, s, course.length, base,
                                             opts.get("theta0"), opts.get("vx0"), given)
        x0 = course.start_states([theta0], [vx0])[0]
        sim = Sim(course.track, surface, x0=x0, theta0=theta0, dt=s.dt, substeps=s.substeps, half_width=s.half_width)
        self.course, self.surface, self._episode_surface, self._sim = course, base, surface, sim
        self._theta = np.array([sim.theta])
        self._progress, self._steps, self._crashed = np.zeros(1), 0, False
        return observe(course, x0[None], self._theta, self._preview)[0], self._info()

    def step(self, action):
        if self._sim is None:
            raise RuntimeError("RaceEnv.step() before reset(): call reset() first")
        s = self.settings
        out = self._sim.step(to_inputs(action, (2,), self.params))
        theta = np.array([out["theta"]])
        d = advance(self._theta, theta, self.course.length)
        self._theta, self._progress = theta, self._progress + d
        self._steps += 1
        self._crashed = bool(out["crashed"])
        reward = float(d[0]) - s.crash_penalty * self._crashed
        terminated = self._crashed or bool(self._progress[0] >= s.laps * self.course.length)
        truncated = self._steps >= s.max_steps
        obs = observe(self.course, out["state"][None], theta, self._preview)[0]
        return obs, reward, terminated, truncated, self._info()

    @property
    def episode_surface(self):
        """The :class:`admpcc.SurfaceMap` of the current episode (random zones included); None
        before the first reset."""
        return self._episode_surface

    def _info(self) -> dict:
        progress = float(self._progress[0])
        return {"progress": progress, "laps": max(0, int(progress // self.course.length)),
                "crashed": self._crashed, "time": self._steps * self.settings.dt}

    def render(self):
        """An RGB frame (height, width, 3) of the car on the track, or None without render_mode."""
        if self.render_mode is None:
            return None
        if self._sim is None:
            raise RuntimeError("RaceEnv.render() before reset(): call reset() first")
        state = self._sim.state
        caption = (f"t {self._steps * self.settings.dt:.2f} s, progress {self._progress[0]:.1f} m, "
                   f"vx {state[3]:.1f} m/s{', crashed' if self._crashed else ''}")
        return self._renderer.frame(self.course, self._episode_surface, state[None], np.array([self._crashed]),
                                    caption)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
