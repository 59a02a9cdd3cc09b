"""Observation and action spaces: gymnasium's when gymnasium is importable, else a small compatible
Box / Dict with the same attributes (shape, dtype, low, high, spaces, contains, sample, seed)."""

from __future__ import annotations

import numpy as np

try:  # pragma: no cover - depends on the machine
    import gymnasium as _gym

    HAVE_GYMNASIUM = True
except ImportError:  # pragma: no cover
    _gym = None
    HAVE_GYMNASIUM = False


class Box:
    """A box of arrays: every element of shape `shape` and `dtype` in [low, high] (gymnasium.spaces.Box)."""

    def __init__(self, low, high, shape, dtype, seed=None):
        self.shape = tuple(int(s) for s in shape)
        self.dtype = np.dtype(dtype)
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), self.shape).copy()
        self.np_random = np.random.default_rng(seed)

    def seed(self, seed=None):
        self.np_random = np.random.default_rng(seed)
        return [seed]

    def contains(self, x) -> bool:
        x = np.asarray(x)
        return (x.shape == self.shape and np.can_cast(x.dtype, self.dtype)
                and bool(np.all(x >= self.low)) and bool(np.all(x <= self.high)))

    __contains__ = contains

    def sample(self):
        if self.dtype.kind in "ui":
            return self.np_random.integers(self.low, self.high, size=self.shape, endpoint=True).astype(self.dtype)
        lo = np.where(np.isfinite(self.low), self.low, -1.0)
        hi = np.where(np.isfinite(self.high), self.high, 1.0)
        return self.np_random.uniform(lo, hi, size=self.shape).astype(self.dtype)

    def __repr__(self):
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"


class Dict:
    """A dict of spaces by key (gymnasium.spaces.Dict)."""

    def __init__(self, spaces, seed=None):
        self.spaces = dict(spaces)
        self.shape = None
        self.dtype = None
        if seed is not None:
            self.seed(seed)

    def seed(self, seed=None):
        for i, s in enumerate(self.spaces.values()):
            s.seed(None if seed is None else seed + i)
        return [seed]

    def __getitem__(self, key):
        return self.spaces[key]

    def keys(self):
        return self.spaces.keys()

    def items(self):
        return self.spaces.items()

    def contains(self, x) -> bool:
        return isinstance(x, dict) and x.keys() == self.spaces.keys() and all(
            s.contains(x[k]) for k, s in self.spaces.items())

    __contains__ = contains

    def sample(self):
        return {k: s.sample() for k, s in self.spaces.items()}

    def __repr__(self):
        return "Dict(" + ", ".join(f"{k!r}: {s}" for k, s in self.spaces.items()) + ")"


def make_box(low, high, shape, dtype):
    if HAVE_GYMNASIUM:
        return _gym.spaces.Box(low=low, high=high, shape=tuple(shape), dtype=np.dtype(dtype))
    return Box(low, high, shape, dtype)


def make_dict(spaces):
    if HAVE_GYMNASIUM:
        return _gym.spaces.Dict(spaces)
    return Dict(spaces)


def batch(space, n):
    """The space of `n` stacked samples of `space` (a leading axis of n)."""
    if isinstance(space, Dict) or (HAVE_GYMNASIUM and isinstance(space, _gym.spaces.Dict)):
        return make_dict({k: batch(s, n) for k, s in space.spaces.items()})
    low = np.broadcast_to(space.low, (n,) + space.shape)
    high = np.broadcast_to(space.high, (n,) + space.shape)
    return make_box(low, high, (n,) + space.shape, space.dtype)
