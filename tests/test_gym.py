"""The Gymnasium environments (``admpcc.gym``): API conformance, the vector env against single
envs, autoreset at a crash, episode ends, seeded randomisation, rendering and clear errors."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import admpcc
from admpcc.gym import ENV_ID, RaceEnv, RaceSettings, RaceVectorEnv, observation_names

# The checker's heuristics about unbounded Box entries (positions, speeds, errors are unbounded
# by nature) and about envs made without gymnasium.make.
ALLOWED_WARNINGS = ("minimum value is -infinity", "maximum value is infinity", "not having a spec")
E_C = observation_names(RaceSettings().preview).index("e_c")


def circle(radius=60.0, n=240, half_width=4.0):
    """A counter-clockwise circle: a lap of 2 pi radius metres with constant curvature."""
    a = 2 * np.pi * np.arange(n) / n
    w = np.full(n, half_width)
    return admpcc.Track.from_arrays(radius * np.sin(a), radius * (1 - np.cos(a)), w, w)


def follow(obs, vx_ref=12.0):
    """Scaled actions of a simple path follower (curvature feed-forward, heading and contour
    feedback, speed hold) from observations (N, 16)."""
    p = admpcc.VehicleParams()
    obs = np.atleast_2d(obs).astype(float)
    delta_cmd = np.arctan(p.L * obs[:, 11]) - 0.8 * obs[:, 9] + 0.15 * obs[:, E_C]
    ddelta = (delta_cmd - obs[:, 6]) / 0.2 / p.ddelta_max
    fa = 0.5 * (vx_ref - obs[:, 3])
    return np.clip(np.column_stack([ddelta, fa]), -1, 1).astype(np.float32)


def checked(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    unexpected = [str(w.message) for w in caught if not any(a in str(w.message) for a in ALLOWED_WARNINGS)]
    assert not unexpected, unexpected


def test_check_env_passes_plain_and_randomised_with_rendering():
    checked(RaceEnv())
    checked(RaceEnv(render_mode="rgb_array", random_start=True, random_zones=3))


def test_make_and_make_vec_use_the_registered_id():
    env = gym.make(ENV_ID, laps=2, time_limit=10.0)
    assert isinstance(env.unwrapped, RaceEnv) and env.unwrapped.settings.laps == 2
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["progress"] == 0.0
    envs = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point", vx0=9.0)
    assert isinstance(envs, RaceVectorEnv) and envs.num_envs == 4
    assert envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (4, 16) and envs.observation_space.contains(obs)
    assert np.all(obs[:, 3] == 9.0)
    obs, reward, *_ = envs.step(envs.action_space.sample())
    assert reward.shape == (4,) and envs.observation_space.contains(obs)


def test_vector_env_matches_single_envs_with_the_same_seeds():
    n, settings = 6, RaceSettings(random_start=True, random_zones=3, time_limit=4.0)
    envs = RaceVectorEnv(n, settings)
    singles = [RaceEnv(settings=settings) for _ in range(n)]
    obs_v, _ = envs.reset(seed=10)
    obs_s = np.array([e.reset(seed=10 + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs_v, obs_s)
    assert [m.zones for m in envs.surfaces] == [e.episode_surface.zones for e in singles]
    rng = np.random.default_rng(3)
    resets = 0
    for k in range(240):
        actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        actions[:, 1] = np.abs(actions[:, 1])  # some cars get far before they crash
        obs_v, rew_v, term_v, trunc_v, info_v = envs.step(actions)
        before_first_reset = resets == 0
        for i, env in enumerate(singles):
            obs, rew, term, trunc, info = env.step(actions[i])
            assert (term, trunc) == (term_v[i], trunc_v[i]), (k, i)
            assert rew == pytest.approx(rew_v[i], abs=1e-9)
            done = term or trunc
            if before_first_reset:  # bit for bit until the vector env first rebuilds its BatchSim
                assert rew == rew_v[i]
                assert info["progress"] == (info_v["final_info"] if done else info_v)["progress"][i]
            if done:
                resets += 1
                np.testing.assert_allclose(info_v["final_obs"][i], obs, rtol=1e-6, atol=1e-6)
                assert info_v["final_info"]["progress"][i] == pytest.approx(info["progress"], abs=1e-9)
                obs, info = env.reset()
                assert envs.surfaces[i].zones == env.episode_surface.zones
            np.testing.assert_allclose(obs_v[i], obs, rtol=1e-6, atol=1e-6)
            assert info_v["laps"][i] == info["laps"] and info_v["crashed"][i] == info["crashed"]
    assert resets >= 10  # crashes and time limits both autoreset


def _crash_setup(mode):
    envs = RaceVectorEnv(3, autoreset_mode=mode)
    first, _ = envs.reset()
    swerve = np.array([[0.0, 0.3], [1.0, 1.0], [0.0, 0.3]], dtype=np.float32)
    for _ in range(200):
        obs, reward, terminated, truncated, info = envs.step(swerve)
        if terminated.any():
            return envs, first, swerve, (obs, reward, terminated, truncated, info)
    raise AssertionError("the swerving car never crashed")


def test_same_step_autoreset_at_a_crash():
    envs, first, swerve, (obs, reward, terminated, truncated, info) = _crash_setup(AutoresetMode.SAME_STEP)
    assert terminated.tolist() == [False, True, False] and not truncated.any()
    assert reward[1] < -envs.settings.crash_penalty + 1.0 and reward[0] > 0
    assert info["_final_obs"].tolist() == [False, True, False] and info["final_obs"][0] is None
    assert abs(info["final_obs"][1][E_C]) > 4.0  # the kart track's half width
    final = info["final_info"]
    assert final["crashed"][1] and final["_crashed"].tolist() == [False, True, False] and final["progress"][1] > 10
    np.testing.assert_array_equal(obs[1], first[1])  # already the next episode's start
    assert info["progress"][1] == 0.0 and not info["crashed"][1] and info["time"][1] == 0.0
    obs, reward, terminated, *_ = envs.step(swerve * [[1], [0], [1]])
    assert not terminated[1] and 0 < reward[1] < 1 and obs[1][3] > 0


def test_next_step_autoreset_at_a_crash():
    envs, first, swerve, (obs, reward, terminated, truncated, info) = _crash_setup("NextStep")
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert terminated.tolist() == [False, True, False] and "final_obs" not in info
    assert abs(obs[1][E_C]) > 4.0  # the crash itself
    obs, reward, terminated, truncated, info = envs.step(swerve)
    np.testing.assert_array_equal(obs[1], first[1])
    assert reward[1] == 0.0 and not terminated[1] and not truncated[1] and reward[0] > 0
    obs, reward, terminated, *_ = envs.step(swerve)
    assert not terminated[1] and reward[1] > 0


def test_rewards_add_up_to_the_simulator_progress_and_laps_terminate():
    env = RaceEnv(track=circle(), laps=1, vx0=12.0, crash_penalty=50.0)
    obs, _ = env.reset(seed=0)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(follow(obs)[0])
        total, steps = total + reward, steps + 1
        assert info["progress"] == env._sim.progress  # the same sum, bit for bit
        if terminated or truncated:
            break
    length = 2 * np.pi * 60.0
    assert terminated and not info["crashed"] and info["laps"] == 1
    assert total == pytest.approx(info["progress"], abs=1e-9) and length <= info["progress"] < length + 1.0
    assert steps == pytest.approx(length / 12.0 / 0.05, rel=0.05)


def test_time_limit_truncates_and_options_set_the_start():
    env = RaceEnv(time_limit=0.5)
    obs, _ = env.reset(options={"theta0": 100.0, "vx0": 5.0})
    assert obs[3] == 5.0 and obs[10] == pytest.approx(100.0 / env.course.length)
    for k in range(10):
        obs, _, terminated, truncated, info = env.step([0.0, 0.0])
    assert truncated and not terminated and info["time"] == pytest.approx(0.5)
    obs, _ = env.reset()
    assert obs[3] == env.settings.vx0 and obs[10] == 0.0  # theta0 and vx0 hold one episode only
    env.reset(options={"track": circle(), "surface": admpcc.SurfaceMap(1.0, [(10.0, 50.0, 0.6)])})
    obs, _ = env.reset()  # track and surface stay
    assert env.course.length == pytest.approx(2 * np.pi * 60.0, rel=1e-3)
    assert env.episode_surface.zones == [(10.0, 50.0, 0.6)]
    assert obs[11] == pytest.approx(1 / 60.0, rel=1e-3)


def test_seeded_randomisation_of_start_and_zones():
    env = RaceEnv(random_start=True, random_zones=4, zone_length=(20.0, 80.0), zone_mu=(0.5, 0.9))
    a, _ = env.reset(seed=7)
    zones = env.episode_surface.zones
    b, _ = env.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    assert env.episode_surface.zones == zones
    starts, counts = set(), set()
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        starts.add(round(float(obs[10]), 6))
        z = env.episode_surface.zones
        counts.add(len(z))
        ends = [0.0] + [e for _, e, _ in z]
        assert all(ends[i] <= s < e <= env.course.length for i, (s, e, _) in enumerate(z))
        assert all(20.0 <= e - s <= 80.0 and 0.5 <= mu <= 0.9 for s, e, mu in z)
        assert 5.0 <= obs[3] <= 12.0
    assert len(starts) == 20 and len(counts) >= 3
    env.reset(options={"surface": 0.8})  # a given surface is used as it is
    assert env.episode_surface.zones == [] and env.episode_surface.default_mu == 0.8


def test_rgb_array_frames():
    env = RaceEnv(render_mode="rgb_array", render_size=(320, 240))
    env.reset()
    env.step([0.0, 0.5])
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 10
    env.step([0.0, 0.5])
    assert not np.array_equal(env.render(), frame)  # the car moved, the caption changed
    envs = RaceVectorEnv(16, render_mode="rgb_array", random_start=True)
    envs.reset(seed=0)
    assert envs.render().shape == (480, 640, 3)
    assert RaceEnv().render() is None


@pytest.mark.parametrize("options, error, match", [
    ({"track": "no-such-track"}, ValueError, "unknown track 'no-such-track'"),
    ({"surface": -0.3}, ValueError, "friction mu must be in .* got -0.3 .negative"),
    ({"surface": "wet"}, TypeError, "peak friction mu or an admpcc.SurfaceMap"),
    ({"surface": admpcc.SurfaceMap(1.2, [(900.0, 2000.0, 0.5)])}, ValueError, "beyond the track length"),
    ({"vx0": -1.0}, ValueError, "'vx0' must be >= 0"),
    ({"theta0": math.nan}, ValueError, "'theta0' must be finite"),
    ({"mu": 1.0}, ValueError, "unknown reset option.*'mu'"),
])
def test_bad_reset_options_are_clear_errors(options, error, match):
    env = RaceEnv()
    env.reset()
    with pytest.raises(error, match=match):
        env.reset(options=options)
    envs = RaceVectorEnv(2)
    with pytest.raises(error, match=match):
        envs.reset(options=options)
    env.step([0.0, 0.0])  # a refused reset leaves the episode as it was


@pytest.mark.parametrize("action, error, match", [
    (np.zeros(3), ValueError, r"shape \(2,\).*got shape \(3,\)"),
    ([math.nan, 0.0], ValueError, "must be finite, got nan at index"),
    ([0.0, math.inf], ValueError, "must be finite"),
    ("left", TypeError, "must be numbers"),
])
def test_bad_actions_are_clear_errors(action, error, match):
    env = RaceEnv()
    env.reset()
    with pytest.raises(error, match=match):
        env.step(action)
    envs = RaceVectorEnv(3)
    envs.reset()
    batch = np.tile(np.asarray(action), (3, 1)) if not isinstance(action, str) else action
    with pytest.raises(error, match=match.replace(r"\(2,\)", r"\(3, 2\)").replace(r"\(3,\)", r"\(3, 3\)")):
        envs.step(batch)


def test_bad_settings_and_calls_are_clear_errors():
    with pytest.raises(TypeError, match="unknown setting.*'lap'"):
        RaceEnv(lap=2)
    with pytest.raises(ValueError, match="laps must be >= 1"):
        RaceEnv(laps=0)
    with pytest.raises(ValueError, match="RaceSettings.track: unknown track"):
        RaceEnv(track="nowhere")
    late_zone = admpcc.SurfaceMap(1.2, [(800.0, 900.0, 0.5)])
    with pytest.raises(ValueError, match="RaceSettings.surface: surface zone .800, 900. m ends beyond"):
        RaceEnv(track=circle(), surface=late_zone)
    env = RaceEnv(surface=late_zone)
    env.reset()
    with pytest.raises(ValueError, match="the surface in force: surface zone .800, 900. m ends beyond"):
        env.reset(options={"track": circle()})
    with pytest.raises(TypeError, match="seed must be an int, None or 3 ints"):
        RaceVectorEnv(3).reset(seed="abc")
    with pytest.raises(ValueError, match="num_envs"):
        RaceVectorEnv(0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        RaceVectorEnv(2, autoreset_mode="Disabled")
    with pytest.raises(RuntimeError, match="reset"):
        RaceEnv().step([0.0, 0.0])
    envs = RaceVectorEnv(3)
    with pytest.raises(ValueError, match="3 numbers, got 2"):
        envs.reset(options={"theta0": [0.0, 10.0]})
    obs, _ = envs.reset(options={"theta0": [0.0, 10.0, 20.0], "vx0": 6.0})
    assert obs[:, 3].tolist() == [6.0] * 3 and obs[2, 10] == pytest.approx(20.0 / envs.course.length)
