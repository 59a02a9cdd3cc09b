"""Errors raise Python exceptions carrying the C++ message (located, with the fix)."""

import numpy as np
import pytest

import difftop


def test_unknown_task_lists_the_registered_ones():
    with pytest.raises(difftop.ConfigError) as e:
        difftop.make("lift_cub")
    assert "lift_cub" in str(e.value) and "lift_cube" in str(e.value)
    assert isinstance(e.value, difftop.InputError) and isinstance(e.value, ValueError)


def test_observation_mode_not_offered():
    with pytest.raises(difftop.ConfigError, match="does not offer observation mode 'depth'"):
        difftop.make("lift_cube", obs=["depth"])


def test_bad_override_names_the_flag(tmp_path):
    with pytest.raises(difftop.ConfigError, match="horizon_steps"):
        difftop.make("lift_cube", set=["task.horizon_steps=-3"])


def test_yaml_error_is_located(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("base: lift_cube\nhorizon_stepz: 10\n")
    with pytest.raises(difftop.ConfigError) as e:
        difftop.make(str(bad))
    assert str(bad) in str(e.value) and "horizon_stepz" in str(e.value)


def test_wrong_action_shape():
    env = difftop.make("lift_cube")
    env.reset(seed=100000)
    with pytest.raises(ValueError, match=r"expected 5 numbers"):
        env.step(np.zeros(3, np.float32))


def test_missing_checkpoint_is_a_data_error(tmp_path):
    with pytest.raises(difftop.DataError) as e:
        difftop.load_policy(str(tmp_path / "nothing"))
    assert "checkpoint.h5" in str(e.value)


def test_foreign_demos_file_is_a_data_error(tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5")
    with pytest.raises(difftop.DataError, match="junk.h5"):
        difftop.train("lift_cube", "bc", "state", str(junk), str(tmp_path / "out"))


def test_unknown_policy_kind(demos_state, tmp_path):
    with pytest.raises(difftop.ConfigError, match="bc_rnn"):
        difftop.train("lift_cube", "bcc", "state", demos_state, str(tmp_path / "out"))


def test_callable_errors():
    with pytest.raises(ValueError, match="the action returned by policy 'bad'"):
        difftop.evaluate(lambda obs: np.zeros(2), task="lift_cube", episodes=1, name="bad")

    def boom(obs):
        raise KeyError("my policy failed")

    with pytest.raises(KeyError, match="my policy failed"):
        difftop.evaluate(boom, task="lift_cube", episodes=1)


def test_test_seeds_must_not_be_training_seeds():
    with pytest.raises(difftop.ConfigError, match="is a training seed"):
        difftop.evaluate(lambda obs: np.zeros(5), task="lift_cube", episodes=1, seed_start=0)
