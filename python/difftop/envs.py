"""The tasks as gymnasium-style environments (difftop.make, difftop.make_vec).

Observations are dicts of numpy arrays under the keys of the demonstration files (docs/python.md):
"agent_pos" (P,) float32 always, "object" (S,) float32 in mode state, "rgb_<camera>" (H, W, 3) uint8 in
mode rgb, "points" (N, 3 or 6) float32 in mode pointcloud. The C++ buffers move into the arrays (no
copy). Actions: action_dim numbers in [-1, 1] (clipped by the environment).
"""

from __future__ import annotations

import numpy as np

from . import _core
from . import spaces as _spaces

try:  # pragma: no cover - depends on the machine
    import gymnasium as _gym

    _EnvBase = _gym.Env
except ImportError:  # pragma: no cover
    _EnvBase = object


def _observation_space(spec):
    return _spaces.make_dict({key: _spaces.make_box(lo, hi, shape, dtype) for key, shape, dtype, lo, hi in spec})


def _modes(obs):
    if isinstance(obs, str):
        return [m.strip() for m in obs.split(",") if m.strip()]
    return list(obs)


class Env(_EnvBase):
    """One task environment with the gymnasium API (a gymnasium.Env when gymnasium is importable).

    reset(seed=s) -> (obs, info); step(action) -> (obs, reward, terminated, truncated, info);
    render() -> (H, W, 3) uint8 of the first camera (or `render_camera`). terminated: the episode ended by
    the task (success held for stop_after_success_steps, a failure); truncated: the horizon.
    info: seed, step, success, success_once, metrics (dict), failure (None or why), end_reason.
    Determinism: the same seed and actions give bit-identical observations (envs/env.h), also against
    the C++ code. Not thread-safe: step an Env from the thread that created it (it owns an EGL context
    once it renders); difftop.make_vec runs several on threads.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task, obs=("state",), set=(), keep_depth=False, stop_after_success_steps=0,
                 render_mode="rgb_array", render_camera=""):
        self._env = _core.Env(task, _modes(obs), list(set), keep_depth, stop_after_success_steps)
        info = self._env.task_info
        self.task = info["name"]
        self.obs_modes = self._env.modes
        self.horizon_steps = info["horizon_steps"]
        self.cameras = [c[0] for c in info["cameras"]]
        self.metadata = dict(Env.metadata, render_fps=info["control_hz"])
        self.render_mode = render_mode
        self.render_camera = render_camera
        self.action_space = _spaces.make_box(-1.0, 1.0, (info["action_dim"],), np.float32)
        self.observation_space = _observation_space(self._env.observation_spec())
        self.spec = None
        self._task_info = info
        self._last_seed = None

    @property
    def task_info(self):
        """name, action_dim, action_names, horizon_steps, control_hz, observations, metrics, cameras,
        eval_seeds / validation_seeds / demo_seeds (seed_start, episodes), config_yaml."""
        return self._task_info

    def reset(self, *, seed=None, options=None):
        if seed is None:  # the next seed after the last one (the first test seed at first)
            seed = self._task_info["eval_seeds"][0] if self._last_seed is None else self._last_seed + 1
        self._last_seed = int(seed)
        return self._env.reset(self._last_seed)

    def step(self, action):
        return self._env.step(action)

    def render(self):
        return self._env.render(self.render_camera)

    def flat_state(self):
        """The simulator state (float64, the demonstration files' `states`: envs/env.h FlatState)."""
        return self._env.flat_state()

    def close(self):
        self._env = None

    @property
    def unwrapped(self):
        return self

    def __repr__(self):
        return f"difftop.Env({self.task!r}, obs={self.obs_modes})"


class VecEnv:
    """num_envs environments of one task, each on its own thread, stepped in parallel without the GIL
    (gymnasium's vector API: batched obs dict, rewards, terminated, truncated, an info dict of arrays).
    Sub-environment i resets with seed + i; with autoreset, one whose episode ended is reset at once with
    its last seed + num_envs (its final observation and info in info["final_observation"][i] and
    info["final_info"][i]). Results are identical to stepping num_envs Envs one by one."""

    def __init__(self, task, num_envs, obs=("state",), set=(), keep_depth=False, stop_after_success_steps=0,
                 autoreset=True):
        self._env = _core.VecEnv(task, num_envs, _modes(obs), list(set), keep_depth, stop_after_success_steps,
                                 autoreset)
        info = self._env.task_info
        self.num_envs = num_envs
        self.task = info["name"]
        self.single_action_space = _spaces.make_box(-1.0, 1.0, (info["action_dim"],), np.float32)
        self.single_observation_space = _observation_space(self._env.observation_spec())
        self.action_space = _spaces.batch(self.single_action_space, num_envs)
        self.observation_space = _spaces.batch(self.single_observation_space, num_envs)
        self._task_info = info

    @property
    def task_info(self):
        return self._task_info

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seed = self._task_info["eval_seeds"][0]
        return self._env.reset(seed if isinstance(seed, int) else [int(s) for s in seed])

    def step(self, actions):
        return self._env.step(actions)

    def close(self):
        self._env = None

    def __repr__(self):
        return f"difftop.VecEnv({self.task!r}, num_envs={self.num_envs})"


def make(task, obs=("state",), **kwargs):
    """A task environment: `task` is a registered name (difftop.tasks()) or the path of a task YAML;
    `obs` the observation modes (state, rgb, pointcloud; a list or "state,rgb"). Keywords: set (a list
    of "task.<path>=<value>" overrides, as --set), keep_depth, stop_after_success_steps, render_camera."""
    return Env(task, obs=obs, **kwargs)


def make_vec(task, num_envs, obs=("state",), **kwargs):
    """num_envs environments of `task` on threads (VecEnv); keywords as make, plus autoreset."""
    return VecEnv(task, num_envs, obs=obs, **kwargs)
