"""Gymnasium environments over the Rust simulator: one car (:class:`RaceEnv`, over
:class:`admpcc.Sim`) and many (:class:`RaceVectorEnv`, over :class:`admpcc.BatchSim`, all cars
in one call of the Rust core).

Importing this package registers both as ``admpcc/Race-v0``::

    import gymnasium, admpcc.gym
    env = gymnasium.make("admpcc/Race-v0", laps=2)
    envs = gymnasium.make_vec("admpcc/Race-v0", num_envs=1024, vectorization_mode="vector_entry_point")

* :mod:`.settings`: :class:`RaceSettings` (the task) and the reset options;
* :mod:`.course`: the track, its reference grid and its outline;
* :mod:`.randomize`: the start and surface of each episode, drawn where the settings ask;
* :mod:`.observation`: the spaces, the observation and the reward's progress;
* :mod:`.env`, :mod:`.vector`: the environments; :mod:`.render`: their ``rgb_array`` frames.
"""

import gymnasium

from .env import RaceEnv
from .observation import observation_names
from .settings import OPTION_KEYS, RaceSettings
from .vector import RaceVectorEnv

__all__ = ["ENV_ID", "OPTION_KEYS", "RaceEnv", "RaceSettings", "RaceVectorEnv", "observation_names"]

ENV_ID = "admpcc/Race-v0"
"""The Gymnasium id of both environments."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="admpcc.gym.env:RaceEnv",
                       vector_entry_point="admpcc.gym.vector:RaceVectorEnv")
