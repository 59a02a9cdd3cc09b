"""The demonstration files, read with h5py, have the layout that docs/python.md and core/demo_file.h
document."""

import h5py
import numpy as np

import difftop


def text(attr):
    """String attributes are fixed-length ASCII: h5py gives numpy bytes."""
    assert isinstance(attr, np.bytes_), type(attr)
    return attr.decode()


def test_demo_file_layout(demos_all_modes):
    info = difftop.task_info("lift_cube")
    with h5py.File(demos_all_modes, "r") as f:
        data = f["data"]
        a = data.attrs
        assert text(a["format"]) == "difftop-demos" and int(a["format_version"]) == 1
        assert text(a["task"]) == "lift_cube"
        assert "name: lift_cube" in text(a["env_meta"])  # the resolved task YAML
        n = int(a["num_demos"])
        assert n >= 1 and int(a["attempted"]) == n + int(a["dropped"])
        obs_keys = text(a["obs_keys"]).split(",")
        cams = [c[0] for c in info["cameras"]]
        assert {"agent_pos", "object", "points"} <= set(obs_keys)
        assert {"rgb_" + c for c in cams} <= set(obs_keys)
        assert sorted(data.keys()) == sorted(f"demo_{k}" for k in range(n))  # contiguous
        total = 0
        for k in range(n):
            demo = data[f"demo_{k}"]
            T = int(demo.attrs["num_samples"])
            total += T
            assert int(demo.attrs["success"]) in (0, 1)
            text(demo.attrs["mode"])
            assert int(demo.attrs["seed"]) >= 0
            na = info["action_dim"]
            for ds in ("actions", "states", "rewards", "dones"):
                assert len(text(demo[ds].attrs["fnv1a64"])) == 16  # the checksum difftop verifies
            assert demo["actions"].dtype == np.float32 and demo["actions"].shape == (T, na)
            assert np.all(np.abs(demo["actions"][()]) <= 1.0)
            assert demo["states"].dtype == np.float64 and demo["states"].ndim == 2 and demo["states"].shape[0] == T
            assert demo["rewards"].dtype == np.float32 and demo["rewards"].shape == (T,)
            dones = demo["dones"][()]
            assert dones.dtype == np.uint8 and dones.shape == (T,) and dones[-1] == 1 and not dones[:-1].any()
            obs = demo["obs"]
            assert obs["agent_pos"].dtype == np.float32 and obs["agent_pos"].shape == (T, 6)
            assert obs["object"].dtype == np.float32 and obs["object"].shape[0] == T
            for cam, h, w in info["cameras"]:
                assert obs["rgb_" + cam].dtype == np.uint8 and obs["rgb_" + cam].shape == (T, h, w, 3)
                if "depth_" + cam in obs:
                    assert obs["depth_" + cam].dtype == np.float32 and obs["depth_" + cam].shape == (T, h, w)
            pts = obs["points"]
            assert pts.dtype == np.float32 and pts.ndim == 3 and pts.shape[0] == T and pts.shape[2] in (3, 6)
        assert int(a["total"]) == total


def test_env_observation_keys_are_the_file_keys(demos_all_modes):
    """What difftop.make returns is what the files store, key for key (so a policy trained on the file
    runs on the environment)."""
    env = difftop.make("lift_cube", obs=["state", "rgb", "pointcloud"])
    obs, _ = env.reset(seed=100000)
    with h5py.File(demos_all_modes, "r") as f:
        stored = f["data/demo_0/obs"]
        for key, value in obs.items():
            assert stored[key].dtype == value.dtype and stored[key].shape[1:] == value.shape, key
