"""difftop from Python: the tasks as gymnasium-style environments, the policies, training, evaluation
(of C++ policies and of your own Python ones) and the benchmark runner. docs/python.md describes it.

    import difftop
    env = difftop.make("lift_cube", obs=["state"])
    obs, info = env.reset(seed=1000)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Errors of configuration or data raise difftop.ConfigError / difftop.DataError (ValueError subclasses)
with the C++ message, which names the file, the place and the fix.
"""

from ._core import ConfigError, DataError, InputError
from ._core import Policy
from ._core import add_to_results, bench, evaluate, load_policy, policies, record_demos, report, task_info, tasks
from ._core import train
from .envs import Env, VecEnv, make, make_vec
from .spaces import HAVE_GYMNASIUM

__all__ = [
    "ConfigError", "DataError", "InputError", "Env", "VecEnv", "Policy", "make", "make_vec", "load_policy",
    "evaluate", "train", "record_demos", "bench", "report", "add_to_results", "tasks", "policies", "task_info",
    "HAVE_GYMNASIUM",
]
