"""bpql: belief projection for reinforcement learning with delayed feedback, on numpy arrays.

The exact tabular side of the BPQL toolkit (NeurIPS 2023, "Belief Projection-Based
Reinforcement Learning for Environments with Delayed Feedback"): finite MDPs, the
constant-delay MDP's augmented space X x A^d, and every quantity of the ``bpql-verify/1``
contract (stationary law, augmented values, beta values, both beta Q fixed points, the
contraction check), computed by the same C++ library as the ``bpql`` command line.

Conventions (the toolkit's tabular contract): states 0..n-1, actions 0..m-1; the augmented
state (s, a_1, ..., a_d) has a_1 the OLDEST pending action and index
``s * m**d + sum_k a_k * m**(d-k)``; there are ``j = n * m**d`` of them.
"""

# The parts live in modules of their own (_mdp, _verify, _envs, _learning, _training); this file
# only gathers their public names.
from . import _bpql
from ._mdp import Mdp, garnet, toy, toy_names, load_mdp, AugmentedSpace, uniform_policy, softmax_policy, belief_matrix
from ._verify import VerifyResult, verify, operators
from ._envs import make, environment_names, DelayedEnv, Box, Discrete

__version__ = _bpql.__version__  # the CMake project's version: the package metadata's and `bpql --version`'s

__all__ = ["Mdp", "garnet", "toy", "toy_names", "load_mdp", "AugmentedSpace", "VerifyResult", "verify",
           "belief_matrix", "uniform_policy", "softmax_policy", "operators", "make", "environment_names",
           "DelayedEnv", "Box", "Discrete"]

from ._learning import learn, LearnResult  # noqa: E402
__all__ += ["learn", "LearnResult"]

if getattr(_bpql, "has_deep", False):
    from ._training import train, resume, load_agent, TrainedAgent, TrainResult  # noqa: E402
    __all__ += ["train", "resume", "load_agent", "TrainedAgent", "TrainResult"]

from . import _gym  # noqa: E402
_gym.register()  # gymnasium.make("bpql/Pendulum-v0", obs_delay=2), where Gymnasium is installed

# The public names are bpql's wherever they are defined (help(), repr of the classes, pickling).
for _name in __all__:
    _obj = globals()[_name]
    if getattr(_obj, "__module__", "").startswith("bpql._") and _obj.__module__ != "bpql._bpql":
        _obj.__module__ = "bpql"
del _name, _obj
