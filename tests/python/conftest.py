"""Shared fixtures of the Python tests (ctest label `python`; tests/CMakeLists.txt runs each file with
PYTHONPATH=<build>/python and DIFFTOP_EXECUTABLE set)."""

import os
import pathlib

import pytest

import difftop

ROOT = pathlib.Path(__file__).resolve().parents[2]
TINY_BC = str(ROOT / "tests" / "data" / "suites" / "bc_tiny.yaml")


@pytest.fixture(scope="session")
def demos_all_modes(tmp_path_factory):
    """lift_cube expert demonstrations recorded by the C++ code with every observation mode."""
    path = tmp_path_factory.mktemp("demos") / "lift_all.h5"
    stats = difftop.record_demos("lift_cube", 2, ["state", "rgb", "pointcloud"], str(path))
    assert stats["kept"] >= 1
    return str(path)


@pytest.fixture(scope="session")
def demos_state(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "lift_state.h5"
    difftop.record_demos("lift_cube", 4, ["state"], str(path))
    return str(path)


@pytest.fixture(scope="session")
def tiny_bc(tmp_path_factory, demos_state):
    """A tiny BC checkpoint trained through difftop.train."""
    out = tmp_path_factory.mktemp("bc")
    summary = difftop.train("lift_cube", "bc", "state", demos_state, str(out), config=TINY_BC, seed=0)
    assert summary["steps"] == 40
    return str(out)


def difftop_executable():
    return os.environ.get("DIFFTOP_EXECUTABLE", str(ROOT / "build" / "difftop"))
