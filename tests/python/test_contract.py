"""The reset / step contract on every registered task in every observation mode it offers."""

import numpy as np
import pytest

import difftop

CASES = [(t, m) for t in difftop.tasks() for m in difftop.task_info(t)["observations"]]


@pytest.mark.parametrize("task,mode", CASES, ids=[f"{t}-{m}" for t, m in CASES])
def test_reset_step_contract(task, mode):
    horizon = 4
    env = difftop.make(task, obs=[mode], set=[f"task.horizon_steps={horizon}"])
    with pytest.raises(RuntimeError, match="before the first reset"):
        env.step(np.zeros(env.action_space.shape, np.float32))
    obs, info = env.reset(seed=100000)
    assert isinstance(obs, dict) and isinstance(info, dict)
    assert env.observation_space.contains(obs)
    assert info["seed"] == 100000
    rng = np.random.default_rng(0)
    for t in range(1, horizon + 1):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        assert set(obs) == set(env.observation_space.spaces)
        assert env.observation_space.contains(obs) or info["failure"], (t, info)
        assert isinstance(reward, float) and np.isfinite(reward)
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
        assert info["step"] == t and info["seed"] == 100000
        assert set(info) >= {"success", "success_once", "metrics", "failure", "end_reason"}
        assert set(info["metrics"]) == set(env.task_info["metrics"])
        if terminated or truncated:
            break
    assert terminated or truncated
    if truncated:
        assert info["step"] == horizon and info["end_reason"] == "horizon" and not terminated
    else:
        assert info["end_reason"] in ("success", "failure")
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(np.zeros(env.action_space.shape, np.float32))
    obs, info = env.reset(seed=100001)  # a new episode after the end
    assert info["step"] == 0


def test_every_registered_task_is_covered():
    assert set(t for t, _ in CASES) == set(difftop.tasks()) and len(difftop.tasks()) >= 5
