"""Random-action rollouts of 1024 cars in ``admpcc/Race-v0`` (one ``RaceVectorEnv``).

All cars are stepped in one call of the Rust core per step; a car that crashes or reaches the
time limit is reset in the same step (``SAME_STEP`` autoreset), its last observation in
``info["final_obs"]``. Prints env steps per second and what the episodes achieved.

    python examples/gym_random_rollouts.py [--cars 1024] [--steps 500]
"""

import argparse
import time

import gymnasium as gym
import numpy as np

import admpcc.gym


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cars", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=500)
    args = parser.parse_args()

    t0 = time.perf_counter()
    envs = gym.make_vec(admpcc.gym.ENV_ID, num_envs=args.cars, vectorization_mode="vector_entry_point",
                        random_start=True, random_zones=2)
    obs, _ = envs.reset(seed=0)
    created = time.perf_counter() - t0
    envs.action_space.seed(0)
    actions = [envs.action_space.sample() for _ in range(100)]
    observations = np.empty((args.steps, *obs.shape), dtype=obs.dtype)
    episodes, progress = 0, []
    t0 = time.perf_counter()
    for k in range(args.steps):
        obs, _, _, _, info = envs.step(actions[k % len(actions)])
        observations[k] = obs
        if "final_info" in info:
            done = info["_final_info"]
            episodes += int(done.sum())
            progress.extend(info["final_info"]["progress"][done])
    elapsed = time.perf_counter() - t0
    print(f"{args.cars} cars x {args.steps} steps in {elapsed:.2f} s: {args.cars * args.steps / elapsed:,.0f} "
          f"env steps/s (created and reset in {1e3 * created:.1f} ms)")
    print(f"{episodes} episodes ended, mean progress {np.mean(progress) if progress else 0.0:.1f} m; "
          f"observations collected: {observations.shape}")


if __name__ == "__main__":
    main()
