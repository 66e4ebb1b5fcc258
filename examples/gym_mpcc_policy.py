"""Drive ``admpcc/Race-v0`` with the project's MPCC as the policy (one car, the kart track).

The policy sees only the environment's observation: the state (its first seven entries) and the
lap fraction, from which it recovers the progress ``theta`` the MPCC is warm-started at. Its
input ``u = [ddelta, Fa]`` (rad/s, N) is scaled to the action space ``[-1, 1]`` by the SPEC
limits. The first run compiles the MPCC's C library (about 30 s, cached afterwards).

    python examples/gym_mpcc_policy.py [--seconds 30]
"""

import argparse
import time

import gymnasium as gym
import numpy as np

import admpcc
import admpcc.gym
from admpcc.controllers import ControllerSettings, MPCCController, Observation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated time limit of the episode (s)")
    args = parser.parse_args()

    env = gym.make(admpcc.gym.ENV_ID, time_limit=args.seconds)
    race = env.unwrapped
    params, length = race.params, race.course.length
    scale = np.array([params.ddelta_max, params.accel_max * params.m])
    controller = MPCCController(race.course.track, ControllerSettings(), race.params, half_width=4.0)

    obs, info = env.reset(seed=0)
    u = np.zeros(2)
    controller.reset(Observation(0.0, obs[:7].astype(float), float(obs[10]) * length, 0.0, 0, u))
    total, t0, done = 0.0, time.perf_counter(), False
    while not done:
        seen = Observation(info["time"], obs[:7].astype(float), float(obs[10]) * length, info["progress"],
                           info["laps"], u)
        u = np.asarray(controller.act(seen).u, dtype=float)
        obs, reward, terminated, truncated, info = env.step((u / scale).astype(np.float32))
        total += reward
        done = terminated or truncated
        if round(info["time"] / race.settings.dt) % 20 == 0 or done:
            print(f"t {info['time']:6.2f} s  progress {info['progress']:7.1f} m  vx {obs[3]:5.2f} m/s  "
                  f"e_c {obs[7]:+5.2f} m  return {total:7.1f}")
    end = "crashed" if info["crashed"] else ("lap done" if terminated else "time limit")
    print(f"{end}: {info['progress']:.1f} m of {length:.1f} m in {info['time']:.2f} s, "
          f"{controller.failures} solver failures, {time.perf_counter() - t0:.1f} s wall")


if __name__ == "__main__":
    main()
