"""Determinism: the same seed and actions give identical observations in Python, and the same as the C++
code gave (the demonstrations it recorded, read with h5py); the vectorized env equals stepping its
environments one by one."""

import h5py
import numpy as np

import difftop


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    return out


def assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k


def test_same_seed_same_observations():
    env = difftop.make("push_t", obs=["state", "rgb"])
    actions = np.random.default_rng(1).uniform(-1, 1, (8,) + env.action_space.shape).astype(np.float32)
    first = rollout(env, 7, actions)
    other = rollout(difftop.make("push_t", obs=["state", "rgb"]), 7, actions)
    for a, b in zip(first, other):
        assert_same(a, b)
    different = rollout(env, 8, actions)
    assert not np.array_equal(first[0]["object"], different[0]["object"])


def test_python_replay_equals_the_cpp_recording(demos_all_modes):
    """Replays the stored actions of each demonstration from its seed: every observation key and the
    simulator state equal what the C++ recorder stored, bit for bit."""
    with h5py.File(demos_all_modes, "r") as f:
        env = difftop.make("lift_cube", obs=["state", "rgb", "pointcloud"])
        for name in sorted(f["data"].keys()):
            demo = f["data"][name]
            actions = demo["actions"][()]
            obs, _ = env.reset(seed=int(demo.attrs["seed"]))
            for t in range(len(actions)):
                for key in obs:
                    stored = demo["obs"][key][t]
                    assert obs[key].dtype == stored.dtype and np.array_equal(obs[key], stored), (name, t, key)
                assert np.array_equal(env.flat_state(), demo["states"][t]), (name, t)
                obs, *_ = env.step(actions[t])


def test_vec_env_equals_one_by_one():
    n, steps = 3, 12
    venv = difftop.make_vec("lift_cube", n, obs=["state", "rgb"], set=["task.horizon_steps=5"])
    envs = [difftop.make("lift_cube", obs=["state", "rgb"], set=["task.horizon_steps=5"]) for _ in range(n)]
    actions = np.random.default_rng(2).uniform(-1, 1, (steps, n) + envs[0].action_space.shape).astype(np.float32)
    vobs, vinfo = venv.reset(seed=500)
    seeds = [500 + i for i in range(n)]
    single = [e.reset(seed=s)[0] for e, s in zip(envs, seeds)]
    autoresets = 0
    for t in range(steps):
        for i in range(n):
            assert_same({k: v[i] for k, v in vobs.items()}, single[i])
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions[t])
        for i, e in enumerate(envs):
            obs, rew, term, trunc, info = e.step(actions[t, i])
            assert (vrew[i], vterm[i], vtrunc[i]) == (rew, term, trunc)
            assert vinfo["seed"][i] == seeds[i] and vinfo["step"][i] == info["step"]
            if term or trunc:  # autoreset: the next seed of this sub-environment
                assert_same(vinfo["final_observation"][i], obs)
                seeds[i] += n
                obs, _ = e.reset(seed=seeds[i])
                autoresets += 1
            else:
                assert vinfo["final_observation"][i] is None
            single[i] = obs
    assert autoresets == n * 2  # horizon 5, 12 steps: two episodes ended in each
