"""A Gymnasium environment of the robot (docs/control.md): ``ciliahop/CiliaHop-v0``.

Importing `ciliahop.envs` registers it, so that ``gymnasium.make("ciliahop/CiliaHop-v0")``
builds a `CiliaHopEnv`. The action is the motor's duty in [−1, 1]; the observation the latest
reading of every sensor (`ciliahop.sensors`). Each `step` simulates `step_s` more from the
previous step's final state (the run resumed bit for bit) under a controller that holds the
action's duty, so an episode is one run of the core cut into steps. The duty is an external
controller's, held inside the core (`control.rate_hz` = `control_rate_hz`, 10 kHz by
default), since a reversed
motor (a negative duty) is a controller's output and not a ``motor.duty``: each action takes
effect at the first update of its step, at most 1 / `control_rate_hz` after the step starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .api import ConfigArg, Result, simulate_batch_resolved, simulate_resolved
from .config import DEFAULT_PRESET, Params, load_params
from .errors import ConfigError
from .sensors import Sensor, SensorSuite, configured_sensors, default_sensors
from .state import HybridState

__all__ = [
    "ENV_ID",
    "CiliaHopEnv",
    "CiliaHopVectorEnv",
    "make_sync_vector_env",
    "make_vector_env",
]

ENV_ID = "ciliahop/CiliaHop-v0"

TERMINATIONS = ("target", "flipped", "escaped")

# the first run of an episode: short enough to leave the start as it is (its samples hold
# t = 0 alone), after which every step is a resumed run
_START_S = 1e-9


class CiliaHopEnv(gym.Env[np.ndarray, np.ndarray]):
    """The robot under a policy that sets the duty every `step_s`.

    Args:
        preset, config, overrides: the robot, as for `ciliahop.simulate`; the duty is the
            action's, and the controller must be the feed-forward one.
        step_s: simulated time per step (s).
        control_rate_hz: the rate at which the duty is updated (Hz): an action takes effect
            at most 1 / this after its step starts.
        sample_rate_hz: the rate of the samples the sensors read (Hz); a multiple of every
            sensor's rate reads them exactly.
        sensors: the sensors (`ciliahop.sensors.Sensor` by name); by default the config's
            `[sensors]` that are on, or `default_sensors()` if none is; `reset(seed=...)`
            reseeds their noise.
        target_x_m: the target's X_G (m); None: `target_distance_m` ahead of the start.
        target_distance_m: see `target_x_m`.
        target_band_m: the target is reached within ± this of it (m).
        progress_weight: reward per metre of progress toward the target (true X_G): the
            decrease of the distance to it over the step.
        energy_weight: penalty per joule of electrical energy drawn over the step.
        target_reward, flip_penalty, escape_penalty: rewards added once when the episode
            ends that way.
        terminate_on: which of "target", "flipped" (|θ| > 90°), "escaped" (the body faster
            than `environment.escape_speed_m_s`) end an episode.
        episode_s: the time limit (s): the episode is truncated after it.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's attribute)

    def __init__(
        self,
        *,
        preset: str | None = DEFAULT_PRESET,
        config: ConfigArg = None,
        overrides: Mapping[str, Any] | None = None,
        step_s: float = 0.01,
        control_rate_hz: float = 10_000.0,
        sample_rate_hz: float = 1000.0,
        sensors: Mapping[str, Sensor] | None = None,
        target_x_m: float | None = None,
        target_distance_m: float = 0.01,
        target_band_m: float = 5e-4,
        progress_weight: float = 1000.0,
        energy_weight: float = 0.0,
        target_reward: float = 10.0,
        flip_penalty: float = 10.0,
        escape_penalty: float = 10.0,
        terminate_on: Sequence[str] = TERMINATIONS,
        episode_s: float = 30.0,
    ) -> None:
        for name, value in (("step_s", step_s), ("episode_s", episode_s)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"`{name}` = {value!r}: must be finite and > 0")
        unknown = sorted(set(terminate_on) - set(TERMINATIONS))
        if unknown:
            raise ConfigError(f"`terminate_on`: {unknown} not among {list(TERMINATIONS)}")
        params = load_params(preset, config, overrides)
        if params.control.kind != "feedforward":
            raise ConfigError("the environment sets the duty: `control.kind` must be feedforward")
        configured = configured_sensors(params)
        # the steps' runs record no sensor columns: the suite reads the sensors across steps
        off = {f"sensors.{kind}.rate_hz": 0.0 for kind in configured}
        self.params: Params = load_params(None, params, {"control.rate_hz": control_rate_hz, **off})
        # resolved and validated once: every step runs these parameters as they are
        self.core_params = self.params.to_core_dict()
        self.step_s = float(step_s)
        self.sample_rate_hz = float(sample_rate_hz)
        if sensors is None:
            sensors = configured or default_sensors()
        self.suite = SensorSuite(
            sensors,
            gravity_m_s2=self.params.environment.gravity_m_s2,
        )
        self.target_x_m = target_x_m
        self.target_distance_m = float(target_distance_m)
        self.target_band_m = float(target_band_m)
        self.progress_weight = float(progress_weight)
        self.energy_weight = float(energy_weight)
        self.target_reward = float(target_reward)
        self.flip_penalty = float(flip_penalty)
        self.escape_penalty = float(escape_penalty)
        self.terminate_on = frozenset(terminate_on)
        self.max_steps = max(round(float(episode_s) / self.step_s), 1)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        n = len(self.suite.labels)
        big = float(np.finfo(np.float32).max)  # unbounded readings, in float32
        self.observation_space = spaces.Box(-big, big, shape=(n,), dtype=np.float32)
        self._state: HybridState | None = None
        self._steps = 0
        self._x = math.nan
        self._target = math.nan

    @property
    def observation_labels(self) -> tuple[str, ...]:
        """``sensor.channel`` of each component of the observation."""
        return self.suite.labels

    def _run(self, duration_s: float, duty: float) -> Result:
        result = simulate_resolved(
            self.params,
            duration_s,
            held_duty=duty,
            rate_hz=self.sample_rate_hz,
            record_accelerations=self.suite.needs_accelerations,
            initial_state=self._state,
            core_params=self.core_params,
        )
        self._record(result)
        return result

    def _record(self, result: Result) -> None:
        """Take a run of this episode's: its final state is the next step's start, and the
        sensors read it."""
        self._state = result.final_state
        self.suite.update(result)

    def _observation(self) -> np.ndarray:
        return self.suite.latest().astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.suite.reset(int(self.np_random.integers(2**63)))
        self._state = None
        self._steps = 0
        return self._started(self._run(_START_S, 0.0))

    def _started(self, start: Result) -> tuple[np.ndarray, dict[str, Any]]:
        """The episode's first observation and info from its first, `_START_S` run."""
        self._x = float(start["x_m"][-1])
        self._target = (
            self._x + self.target_distance_m if self.target_x_m is None else self.target_x_m
        )
        return self._observation(), {"t_s": 0.0, "x_m": self._x, "target_x_m": self._target}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        return self._stepped(self._run(self.step_s, self.duty(action)))

    def duty(self, action: np.ndarray) -> float:
        """The duty an action sets, clipped to [−1, 1]."""
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        return float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], -1.0, 1.0))

    def _stepped(self, result: Result) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """`step`'s return from the step's run (already recorded)."""
        self._steps += 1
        if len(result):
            x, theta = float(result["x_m"][-1]), float(result["theta_rad"][-1])
        else:  # the core stopped the run before its first sample: where it stopped
            y = self._state.raw["y"] if self._state is not None else [self._x, 0.0, 0.0]
            x, theta = float(y[0]), float(y[2])
        stop = str(result.stats.get("stop_reason", "duration"))
        energy = float(result.summary["energy_drawn_j"])
        progress = abs(self._x - self._target) - abs(x - self._target)
        self._x = x
        reached = abs(x - self._target) <= self.target_band_m
        flipped = abs(theta) > math.pi / 2 or stop == "flipped"
        escaped = float(result.summary["escape_speed_ratio"]) >= 1.0 or stop == "escaped"
        reward = self.progress_weight * progress - self.energy_weight * energy
        terminated = False
        for name, happened, bonus in (
            ("target", reached, self.target_reward),
            ("flipped", flipped, -self.flip_penalty),
            ("escaped", escaped, -self.escape_penalty),
        ):
            if happened and name in self.terminate_on:
                terminated = True
                reward += bonus
        # a run the core stopped (flipped, escaped, a run.target_x_m reached, stuck) ends the
        # episode whatever `terminate_on` says: it would stop again at once
        terminated = terminated or stop != "duration"
        truncated = not terminated and self._steps >= self.max_steps
        info = {
            "t_s": self._steps * self.step_s,
            "x_m": x,
            "theta_rad": theta,
            "energy_drawn_j": energy,
            "target_reached": reached,
            "flipped": flipped,
            "escaped": escaped,
            "stop_reason": stop,
        }
        return self._observation(), float(reward), terminated, truncated, info


class CiliaHopVectorEnv(gym.vector.VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """`num_envs` robots, each a `CiliaHopEnv(**kwargs)`, stepped by one call of the core's
    batch (`ciliahop.simulate_batch`'s, on its thread pool) rather than one call each.

    Its observations, rewards, terminations, truncations and infos are those of a
    `gymnasium.vector.SyncVectorEnv` of the same environments, bit for bit: the robots' runs
    are the same, only made together. An episode that ends is reset at the next step (the
    "next step" autoreset of gymnasium's vector environments), whose reward is 0.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's attribute)
        "render_modes": [],
        "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"`num_envs` = {num_envs!r}: must be an integer ≥ 1")
        self.envs = [CiliaHopEnv(**kwargs) for _ in range(num_envs)]
        first = self.envs[0]
        self.num_envs = num_envs
        self.single_action_space = first.action_space
        self.single_observation_space = first.observation_space
        self.action_space = gym.vector.utils.batch_space(first.action_space, num_envs)
        self.observation_space = gym.vector.utils.batch_space(first.observation_space, num_envs)
        self._autoreset = np.zeros(num_envs, dtype=np.bool_)

    @property
    def observation_labels(self) -> tuple[str, ...]:
        """``sensor.channel`` of each component of an environment's observation."""
        return self.envs[0].observation_labels

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every robot; an int seed seeds robot i with seed + i, as SyncVectorEnv does."""
        if options is not None and "reset_mask" in options:
            raise ConfigError("`options['reset_mask']`: not supported; reset every robot")
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ConfigError(f"`seed`: {len(seeds)} seeds for {self.num_envs} environments")
        self._autoreset[:] = False
        observations: list[np.ndarray] = []
        infos: dict[str, Any] = {}
        for i, (env, one_seed) in enumerate(zip(self.envs, seeds, strict=True)):
            observation, info = env.reset(seed=one_seed, options=options)
            observations.append(observation)
            infos = self._add_info(infos, info, i)
        return np.stack(observations), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions).reshape(self.num_envs, -1)
        stepping = [i for i in range(self.num_envs) if not self._autoreset[i]]
        first = self.envs[0]
        results = simulate_batch_resolved(
            [self.envs[i].params for i in stepping],
            first.step_s,
            rate_hz=first.sample_rate_hz,
            record_accelerations=first.suite.needs_accelerations,
            initial_states=[self.envs[i]._state for i in stepping],
            held_duties=[self.envs[i].duty(actions[i]) for i in stepping],
            core_params=[self.envs[i].core_params for i in stepping],
            raise_on_failure=True,
        )
        stepped = dict(zip(stepping, results, strict=True))
        observations = []
        rewards = np.zeros(self.num_envs)
        terminations = np.zeros(self.num_envs, dtype=np.bool_)
        truncations = np.zeros(self.num_envs, dtype=np.bool_)
        infos: dict[str, Any] = {}
        for i, env in enumerate(self.envs):
            if i in stepped:
                env._record(stepped[i])
                observation, rewards[i], terminations[i], truncations[i], info = env._stepped(
                    stepped[i]
                )
            else:
                observation, info = env.reset()
            observations.append(observation)
            infos = self._add_info(infos, info, i)
        self._autoreset = terminations | truncations
        return np.stack(observations), rewards, terminations, truncations, infos


def make_vector_env(num_envs: int, **kwargs: Any) -> CiliaHopVectorEnv:
    """`num_envs` copies of `CiliaHopEnv(**kwargs)` stepped together through the core's batch
    (a `CiliaHopVectorEnv`)."""
    return CiliaHopVectorEnv(num_envs, **kwargs)


def make_sync_vector_env(num_envs: int, **kwargs: Any) -> gym.vector.SyncVectorEnv:
    """`num_envs` copies of `CiliaHopEnv(**kwargs)` stepped one after the other (a
    `gymnasium.vector.SyncVectorEnv`): the reference `CiliaHopVectorEnv` equals."""
    factories: list[Callable[[], gym.Env[Any, Any]]] = [
        lambda: CiliaHopEnv(**kwargs) for _ in range(num_envs)
    ]
    return gym.vector.SyncVectorEnv(factories)


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="ciliahop.envs:CiliaHopEnv")
