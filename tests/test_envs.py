"""The Gymnasium environment (docs/control.md, "A Gymnasium environment")."""

from __future__ import annotations

import warnings

import ciliahop
import gymnasium
import numpy as np
import pytest
from ciliahop.api import simulate_resolved
from ciliahop.envs import ENV_ID, CiliaHopEnv, CiliaHopVectorEnv, make_vector_env
from ciliahop.errors import ConfigError
from gymnasium.utils.env_checker import check_env

X_REST_M = 0.05081539023445409  # the default robot's rest


def test_it_passes_the_environment_checker():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not a warning either
        check_env(CiliaHopEnv(episode_s=0.1), skip_render_check=True)


def test_it_is_registered_on_import():
    env = gymnasium.make(ENV_ID, step_s=0.02, overrides={"body.x0_m": 0.1})
    assert ENV_ID == "ciliahop/CiliaHop-v0"
    obs, info = env.reset(seed=0)
    assert obs.shape == (7,) and obs.dtype == np.float32
    assert info["x_m"] == pytest.approx(X_REST_M + 0.05)
    env.close()


@pytest.mark.slow
def test_constant_duty_steps_make_the_uninterrupted_run():
    env = CiliaHopEnv()
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(np.array([0.5], np.float32))
        assert not (terminated or truncated)
    # the same run as one, the duty 0 until the first update after t = 0 (0.1 ms)
    whole = ciliahop.simulate(
        1.0,
        overrides={"control.rate_hz": 1e4},
        controller=lambda t, _obs: 0.0 if t < 5e-5 else 0.5,
    )
    assert info["t_s"] == pytest.approx(1.0)
    assert info["x_m"] == pytest.approx(whole["x_m"][-1], abs=1e-12)


def test_reset_seeds_the_noise_and_not_the_robot():
    env = CiliaHopEnv()

    def episode(seed):
        obs = [env.reset(seed=seed)[0]]
        xs = []
        for duty in (0.3, 0.8, -0.5, 1.0, 0.0):
            o, _, _, _, info = env.step(np.array([duty], np.float32))
            obs.append(o)
            xs.append(info["x_m"])
        return np.array(obs), np.array(xs)

    a, xa = episode(5)
    b, _ = episode(5)
    c, xc = episode(6)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.array_equal(xa, xc)  # the noise does not move the robot
    # successive episodes without a seed differ in their noise
    env.reset(seed=5)
    assert not np.array_equal(env.reset()[0], a[0])
    # the observation is the sensors' latest readings: mocap X within 5σ of the truth
    assert abs(a[-1][0] - xa[-1]) < 5e-4


def test_the_rewards_are_progress_and_energy():
    env = CiliaHopEnv(progress_weight=1000.0, energy_weight=0.0)
    _, info = env.reset(seed=1)
    x0, target = info["x_m"], info["target_x_m"]
    assert target == pytest.approx(X_REST_M + 0.01)
    total = 0.0
    for _ in range(50):
        _, reward, _, _, info = env.step(np.array([1.0], np.float32))
        total += reward
    # mm of progress toward the target
    assert total == pytest.approx(1000.0 * (abs(x0 - target) - abs(info["x_m"] - target)))
    env = CiliaHopEnv(progress_weight=0.0, energy_weight=1e6)
    env.reset(seed=1)
    energy = 0.0
    for _ in range(50):
        _, reward, _, _, info = env.step(np.array([1.0], np.float32))
        assert reward == pytest.approx(-1e6 * info["energy_drawn_j"])
        energy += info["energy_drawn_j"]
    whole = ciliahop.simulate(0.5, overrides={"motor.duty": 1.0})
    # the duty 0 over the first 0.1 ms
    assert energy == pytest.approx(whole.summary["energy_drawn_j"], rel=1e-6)


@pytest.mark.slow
def test_target_reached_terminates_and_the_time_limit_truncates():
    env = CiliaHopEnv(target_x_m=X_REST_M + 2e-4, target_band_m=5e-5, target_reward=10.0)
    env.reset(seed=0)
    for _ in range(1000):
        _, reward, terminated, truncated, info = env.step(np.array([1.0], np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["target_reached"]
    assert abs(info["x_m"] - (X_REST_M + 2e-4)) <= 5e-5
    assert reward > 10.0 - 1.0
    assert 0.1 < info["t_s"] < 10.0
    env = CiliaHopEnv(episode_s=0.05, terminate_on=())
    env.reset(seed=0)
    flags = [env.step(np.array([0.5], np.float32))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_flipping_terminates():
    # a pitched start well past 90°: flipped at the first step
    env = CiliaHopEnv(overrides={"body.theta0_rad": 2.0, "body.z0_m": 0.2}, flip_penalty=3.0)
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.array([0.0], np.float32))
    assert info["flipped"] and terminated and reward < -2.0


def test_bad_options_are_refused():
    with pytest.raises(ConfigError, match="terminate_on"):
        CiliaHopEnv(terminate_on=("bored",))
    with pytest.raises(ConfigError, match=r"control\.kind"):
        CiliaHopEnv(overrides={"control.kind": "speed"})
    with pytest.raises(ConfigError, match="step_s"):
        CiliaHopEnv(step_s=0.0)


def test_the_vector_form_steps_several_robots():
    envs = make_vector_env(3, step_s=0.02)
    obs, _ = envs.reset(seed=[1, 2, 3])
    assert obs.shape == (3, 7)
    obs, rewards, *_ = envs.step(np.array([[1.0], [0.0], [-1.0]], np.float32))
    assert obs.shape == (3, 7) and rewards.shape == (3,)
    # the motor's speed follows each duty's sign
    speed = obs[:, 6]
    assert speed[0] > 10.0 and abs(speed[1]) < 10.0 and speed[2] < -10.0
    envs.close()


@pytest.mark.slow
def test_the_step_rate_benchmark_runs():
    import re
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_env.py"
    done = subprocess.run(
        [sys.executable, str(script), "--steps", "20", "--num-envs", "2", "--batch", "2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    rates = [float(m) for m in re.findall(r"^\| [^|]+ \| (\d+) \|", done.stdout, re.M)]
    assert len(rates) == 3 and all(r > 10 for r in rates), done.stdout


def test_the_batch_vector_env_equals_single_envs():
    # 0.05 s episodes of 5 steps: the 12 steps end two episodes and reset them the step after
    options = {"episode_s": 0.05, "energy_weight": 1e3}
    robots = 3
    vector = CiliaHopVectorEnv(robots, **options)
    singles = [CiliaHopEnv(**options) for _ in range(robots)]
    obs, _ = vector.reset(seed=5)
    for i, env in enumerate(singles):
        assert np.array_equal(obs[i], env.reset(seed=5 + i)[0])
    actions = np.random.default_rng(1).uniform(-1.0, 1.0, size=(12, robots, 1))
    ended = [False] * robots
    resets = 0
    for action in actions.astype(np.float32):
        obs, rewards, terminated, truncated, infos = vector.step(action)
        for i, env in enumerate(singles):
            if ended[i]:  # the next-step autoreset of gymnasium's vector environments
                single_obs, info = env.reset()
                single_reward, single_terminated, single_truncated = 0.0, False, False
                resets += 1
            else:
                single_obs, single_reward, single_terminated, single_truncated, info = env.step(
                    action[i]
                )
                assert infos["x_m"][i] == pytest.approx(info["x_m"], rel=0, abs=1e-12)
            assert np.array_equal(obs[i], single_obs)
            assert rewards[i] == pytest.approx(single_reward, rel=0, abs=1e-12)
            assert (terminated[i], truncated[i]) == (single_terminated, single_truncated)
            ended[i] = single_terminated or single_truncated
    assert resets == 2 * robots


def test_the_batch_vector_env_makes_one_core_call_per_step(monkeypatch):
    from ciliahop import _core

    calls = {"simulate": 0, "simulate_batch": 0}

    def counted(name):
        original = getattr(_core, name)

        def call(*args, **kwargs):
            calls[name] += 1
            return original(*args, **kwargs)

        return call

    envs = make_vector_env(4, step_s=0.02)
    envs.reset(seed=0)
    for name in calls:
        monkeypatch.setattr(_core, name, counted(name))
    for _ in range(5):
        envs.step(np.full((4, 1), 0.5, np.float32))
    assert calls == {"simulate": 0, "simulate_batch": 5}


def test_the_batch_goes_on_from_states_under_held_duties():
    start = ciliahop.simulate(0.05, overrides={"motor.duty": 0.5})
    batch = ciliahop.simulate_batch(
        [{}, {}, {}],
        0.05,
        initial_states=[start.final_state, None, start.final_state.to_dict()],
        held_duties=[-0.6, None, None],
    )
    reversed_ = ciliahop.simulate(
        0.05, initial_state=start.final_state, controller=lambda _t, _o: -0.6
    )
    fresh = ciliahop.simulate(0.05)
    resumed = ciliahop.simulate(0.05, initial_state=start.final_state)
    for result, single in zip(batch, (reversed_, fresh, resumed), strict=True):
        for name in single.columns:
            assert np.array_equal(result[name], single[name]), name
        assert result.final_state.raw == single.final_state.raw
    assert batch[0]["motor_speed_rad_s"][-1] < 0.0 < batch[2]["motor_speed_rad_s"][-1]
    # one run holding the duty in the core is the Python controller's run too
    held = simulate_resolved(start.params, 0.05, initial_state=start.final_state, held_duty=-0.6)
    for name in reversed_.columns:
        assert np.array_equal(held[name], reversed_[name]), name
    with pytest.raises(ConfigError, match=r"`held_duty` = -2: must be a number in \[−1, 1\]"):
        simulate_resolved(start.params, 0.05, held_duty=-2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"held_duties": [0.5]}, r"`held_duties` has 1 entries for 2 runs"),
        ({"held_duties": [0.5, 1.5]}, r"`held_duties\[1\]` = 1.5: must be a number in \[−1, 1\]"),
        ({"held_duties": [0.5, float("nan")]}, r"`held_duties\[1\]` = nan"),
        ({"initial_states": [None, 3]}, r"^initial_states\[1\]: `initial_state` must be a saved"),
        ({"initial_states": {"t_s": 0}}, r"`initial_states` = .*: must be a list of states"),
    ],
)
def test_the_batch_refuses_bad_states_and_duties(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        ciliahop.simulate_batch([{}, {}], 0.01, **kwargs)
