"""Spaces: shapes, dtypes and bounds of the action and observation spaces, and that the observations
of reset, step and render lie in them."""

import numpy as np
import pytest

import difftop


def test_action_space():
    env = difftop.make("lift_cube")
    s = env.action_space
    assert s.shape == (env.task_info["action_dim"],)
    assert s.dtype == np.float32
    assert np.all(s.low == -1.0) and np.all(s.high == 1.0)
    assert s.contains(s.sample())


def test_state_observation_space():
    env = difftop.make("lift_cube", obs=["state"])
    space = env.observation_space
    assert set(space.spaces) == {"agent_pos", "object"}
    assert space["agent_pos"].shape == (6,) and space["agent_pos"].dtype == np.float32
    obs, info = env.reset(seed=100000)
    assert set(obs) == {"agent_pos", "object"}
    for k, v in obs.items():
        assert v.shape == space[k].shape and v.dtype == space[k].dtype, k
    assert space.contains(obs)
    assert info["seed"] == 100000 and info["step"] == 0


def test_image_and_point_spaces():
    env = difftop.make("lift_cube", obs=["rgb", "pointcloud"])
    cams = env.task_info["cameras"]
    space = env.observation_space
    for name, h, w in cams:
        box = space["rgb_" + name]
        assert box.shape == (h, w, 3) and box.dtype == np.uint8
        assert np.all(box.low == 0) and np.all(box.high == 255)
    assert space["points"].dtype == np.float32 and space["points"].shape[1] in (3, 6)
    assert "object" not in space.spaces  # privileged state only in mode state
    obs, _ = env.reset(seed=100001)
    assert space.contains(obs)
    obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert space.contains(obs)
    name, h, w = cams[0]
    frame = env.render()
    assert frame.shape == (h, w, 3) and frame.dtype == np.uint8 and frame.any()


def test_observations_are_not_copies():
    """The arrays own the C++ buffers (a capsule), no copy of them is kept."""
    env = difftop.make("lift_cube", obs=["rgb"])
    obs, _ = env.reset(seed=100002)
    rgb = next(v for k, v in obs.items() if k.startswith("rgb_"))
    assert rgb.flags["C_CONTIGUOUS"] and rgb.flags["OWNDATA"] is False and rgb.base is not None


def test_vec_spaces():
    venv = difftop.make_vec("lift_cube", 2)
    assert venv.action_space.shape == (2, venv.task_info["action_dim"])
    assert venv.observation_space["agent_pos"].shape == (2, 6)
    obs, info = venv.reset(seed=100000)
    assert obs["agent_pos"].shape == (2, 6)
    assert list(info["seed"]) == [100000, 100001]


@pytest.mark.skipif(not difftop.HAVE_GYMNASIUM, reason="gymnasium is not installed")
def test_gymnasium_spaces():  # pragma: no cover - depends on the machine
    import gymnasium

    env = difftop.make("lift_cube")
    assert isinstance(env, gymnasium.Env)
    assert isinstance(env.action_space, gymnasium.spaces.Box)
