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

import re as _re

import numpy as _np

from . import _bpql
from . import _args

__version__ = _bpql.__version__  # the CMake project's version: the package metadata's and `bpql --version`'s

__all__ = ["Mdp", "garnet", "toy", "toy_names", "load_mdp", "AugmentedSpace", "VerifyResult", "verify",
           "belief_matrix", "uniform_policy", "softmax_policy", "operators", "make", "environment_names",
           "DelayedEnv", "Box", "Discrete"]


class Mdp:
    """A finite MDP: transitions P, rewards R and discount gamma.

    ``Mdp(P, R, gamma, initial=None, name="")``: ``P`` is an array of shape (m, n, n), one
    row-stochastic n x n matrix per action, or a list of m ``scipy.sparse`` n x n matrices;
    ``R`` has shape (n, m); ``initial`` is the initial law (default uniform). Every row must
    sum to 1 within 1e-9 with no negative or non-finite entry, rewards must be finite and
    gamma in (0, 1): otherwise ``ValueError`` names the offending entry.
    """

    def __init__(self, P, R, gamma, initial=None, name=""):
        if isinstance(P, (list, tuple)):
            P = [_as_csr_triple(p, i) for i, p in enumerate(P)]
        self._mdp = _bpql._make_mdp(P, _np.asarray(R, dtype=float), float(gamma),
                                    None if initial is None else _np.asarray(initial, dtype=float), str(name))

    @classmethod
    def _wrap(cls, core):
        mdp = cls.__new__(cls)
        mdp._mdp = core
        return mdp

    @property
    def num_states(self):
        """n, the number of states."""
        return self._mdp.num_states

    @property
    def num_actions(self):
        """m, the number of actions."""
        return self._mdp.num_actions

    @property
    def gamma(self):
        """The discount in (0, 1)."""
        return self._mdp.gamma

    @property
    def name(self):
        """The MDP's name (a generator's description, or the file's name field)."""
        return self._mdp.name

    @property
    def R(self):
        """Expected rewards, shape (n, m), read-only (a view, no copy)."""
        return self._mdp.R

    @property
    def initial(self):
        """The initial law, shape (n,), read-only."""
        return self._mdp.initial

    @property
    def P(self):
        """Transitions as a dense array of shape (m, n, n) (a copy; see ``P_sparse``)."""
        n = self.num_states
        out = _np.zeros((self.num_actions, n, n))
        for a in range(self.num_actions):
            indptr, indices, data = self._mdp._csr(a)
            rows = _np.repeat(_np.arange(n), _np.diff(indptr))
            out[a, rows, indices] = data
        return out

    @property
    def P_sparse(self):
        """Transitions as a list of m ``scipy.sparse.csr_matrix`` of shape (n, n)."""
        import scipy.sparse
        n = self.num_states
        out = []
        for a in range(self.num_actions):
            indptr, indices, data = self._mdp._csr(a)
            out.append(scipy.sparse.csr_matrix((data, indices, indptr), shape=(n, n)))
        return out

    def save(self, path):
        """Writes the MDP as a ``bpql-mdp/1`` file (replaced atomically)."""
        self._mdp.save(str(path))

    def __repr__(self):
        return f"bpql.Mdp(n={self.num_states}, m={self.num_actions}, gamma={self.gamma!r}, name={self.name!r})"


def _as_csr_triple(p, action):
    try:
        import scipy.sparse
    except ImportError as error:  # pragma: no cover - scipy is a Debian dependency
        raise ValueError("P: a list of matrices needs scipy") from error
    if not scipy.sparse.issparse(p):
        p = scipy.sparse.csr_matrix(_np.asarray(p, dtype=float))
    else:
        _check_sparse_structure(p, action)
    p = scipy.sparse.csr_matrix(p, dtype=float)
    if p.shape[0] != p.shape[1]:
        raise ValueError(f"P[{action}]: expected a square matrix, got shape {p.shape}")
    p.sum_duplicates()
    return (p.indptr.astype(_np.int64), p.indices.astype(_np.int64), p.data)


def _check_sparse_structure(p, action):
    """Refuses a sparse matrix whose index arrays do not describe a matrix, before scipy's
    compiled routines (sum_duplicates, conversions) read past their ends: an ``indptr`` past
    the end of ``indices`` corrupted the heap."""
    try:
        if p.format in ("csr", "csc", "bsr"):
            p.check_format(full_check=True)
        elif p.format == "coo":
            rows, cols = (_np.asarray(a) for a in p.coords) if hasattr(p, "coords") else (p.row, p.col)
            if not (len(rows) == len(cols) == len(p.data)):
                raise ValueError("row, col and data differ in length")
            if len(rows) and (rows.min() < 0 or cols.min() < 0 or rows.max() >= p.shape[0] or cols.max() >= p.shape[1]):
                raise ValueError("an index is outside the shape")
    except ValueError as error:
        raise ValueError(f"P[{action}]: not a well-formed {p.format} matrix ({error})") from None


def garnet(n, m, branching, seed, gamma=0.9):
    """The Garnet(n, m, branching) MDP of ``seed``: the same arguments give the same MDP as
    ``bpql verify --garnet n,m,branching --seed seed --discount gamma`` (the CLI's default
    discount, 0.9, is this default)."""
    return Mdp._wrap(_bpql._garnet(_args.integer(n, "n", low=1), _args.integer(m, "m", low=1),
                                   _args.integer(branching, "branching", low=1), _args.integer(seed, "seed", low=0),
                                   _args.real(gamma, "gamma")))


def toy(name, gamma=0.9):
    """A built-in toy MDP (``toy_names()``: two-state, ring, gridworld) with discount gamma."""
    return Mdp._wrap(_bpql._toy(_args.text(name, "name"), _args.real(gamma, "gamma")))


def toy_names():
    """Names of the built-in toy MDPs."""
    return list(_bpql._toy_names())


def load_mdp(path):
    """Reads a ``bpql-mdp/1`` file; ``ValueError`` names the file and the offending entry."""
    return Mdp._wrap(_bpql._load_mdp(str(path)))


class AugmentedSpace:
    """X x A^d with the contract's index order.

    ``size`` is j = n m^d; ``index(s, actions)`` the index of (s, a_1..a_d) with a_1 the
    oldest pending action; ``decode(k)`` gives ``(s, (a_1, ..., a_d))`` back.
    """

    def __init__(self, n, m, delay):
        self._space = _bpql._AugmentedSpace(_args.integer(n, "n", low=1), _args.integer(m, "m", low=1),
                                            _args.integer(delay, "delay", low=0))

    num_states = property(lambda self: self._space.num_states, doc="n")
    num_actions = property(lambda self: self._space.num_actions, doc="m")
    delay = property(lambda self: self._space.delay, doc="d")
    size = property(lambda self: self._space.size, doc="j = n * m**d")

    def index(self, s, actions=()):
        """Index of the augmented state (s, a_1, ..., a_d)."""
        return self._space.index(_args.integer(s, "s"), [_args.integer(a, "actions") for a in actions])

    def decode(self, k):
        """``(s, (a_1, ..., a_d))`` of index k."""
        return self._space.decode(_args.integer(k, "k"))

    def __len__(self):
        return self.size

    def __repr__(self):
        return f"bpql.AugmentedSpace(n={self.num_states}, m={self.num_actions}, delay={self.delay})"


def uniform_policy(mdp, delay):
    """The uniform augmented policy, shape (j, m)."""
    return _bpql._uniform_policy(AugmentedSpace(mdp.num_states, mdp.num_actions, delay)._space)


def softmax_policy(mdp, delay, seed, temperature):
    """The ``softmax:SEED:TEMP`` augmented policy of the CLI (random logits / TEMP per
    augmented state), shape (j, m)."""
    return _bpql._softmax_policy(AugmentedSpace(mdp.num_states, mdp.num_actions, delay)._space,
                                 _args.integer(seed, "seed", low=0), _args.real(temperature, "temperature"))


def belief_matrix(mdp, delay):
    """The belief matrix B (j x n): row (s, a_1..a_d) is e_s P_{a_1} ... P_{a_d}."""
    return _bpql._belief_matrix(mdp._mdp, _args.integer(delay, "delay", low=0))


_SOFTMAX = _re.compile(r"^softmax:(\d+):([^:]+)$")
class VerifyResult:
    """Every quantity of the ``bpql-verify/1`` contract for one (MDP, delay, policy).

    Arrays are read-only numpy views of the C++ result (no copy): ``stationary`` (j),
    ``augmented_values`` (j), ``augmented_q`` (j, m), ``beta_values`` (n),
    ``beta_q_projected`` (n, m), ``beta_q_sampled`` (n, m, NaN where its weight is zero, i.e.
    where the JSON has null), ``beta_q_sampled_weight`` (n, m), ``beta_values_least_squares``
    (n), ``weights_used`` (j, the projection's weights). Numbers: ``residual_w_norm``,
    ``projection_w_error``, ``q_residual_w_norm``, ``discount``, ``alpha``, ``delay``,
    ``num_states``, ``num_actions``, ``augmented_states``, ``irreducible``, ``weights``
    (the weights' source), ``engine``, ``threads``; ``contraction`` is a dict (``gamma``,
    ``modulus``, ``spectral_radius``, ...). ``to_dict()`` is exactly the JSON document.
    ``aux``: with ``verify(..., aux_delay=n)``, the auxiliary-delay objects of
    ``bpql verify --aux-delay n`` (docs/aux-delay.md) as a dict: ``aux_delay``,
    ``augmented_states`` (j_n), the arrays ``values`` (V_n, j_n), ``values_iterated``,
    ``q_projected`` and ``q_sampled`` (j_n, m; NaN where undefined), ``q_sampled_weight``, and
    ``residual_w_norm``, ``projection_w_error``, ``q_residual_w_norm``, ``gram_rank``; the
    document's ``aux_delay`` object (with the contraction numbers) is ``to_dict()["aux_delay"]``.
    None without ``aux_delay``.
    """

    def __init__(self, core):
        self._core = core
        for key, value in core._vectors.items():
            setattr(self, key, value)
        for key, value in core._scalars.items():
            setattr(self, key, value)
        self.aux = core._aux
        self._dict = None

    def to_dict(self):
        """The ``bpql-verify/1`` document as Python objects (``None`` where the JSON has null)."""
        if self._dict is None:
            self._dict = self._core.to_dict()
        return self._dict

    @property
    def contraction(self):
        """The contraction check: ``gamma``, ``modulus`` (||Pi_W gamma P||_W), ``spectral_radius``."""
        return dict(self.to_dict()["contraction"])

    def write_json(self, path):
        """Writes the ``bpql-verify/1`` document to ``path`` atomically (as ``bpql verify --json``)."""
        self._core.write_json(str(path))

    def report(self):
        """The readable report that ``bpql verify`` prints."""
        return self._core.report()

    def __repr__(self):
        return (f"bpql.VerifyResult(n={self.num_states}, m={self.num_actions}, delay={self.delay}, "
                f"j={self.augmented_states}, engine={self.engine!r})")


def verify(mdp, delay=2, policy="softmax:1:1", alpha=0.0, weights="stationary", engine="auto", memory_limit=None,
           threads=None, aux_delay=None, aux_dense_limit=2000):
    """Every exact quantity of the constant-delay MDP (mdp, delay) under an augmented policy.

    mdp: an ``Mdp``. delay: d >= 0 (the observation delay; d = 0 is the plain MDP; default 2).
    policy: ``"uniform"``, ``"softmax:SEED:TEMP"`` (the CLI's random policy; default
        ``"softmax:1:1"``, the CLI's), or an array of shape (j, m) in the contract's augmented
        index order, rows summing to 1. Every default is ``bpql verify``'s, so the same call in
        both doors gives the same document.
    alpha: soft-evaluation temperature >= 0 (0: ordinary evaluation).
    weights: ``"stationary"`` (the hypothesis of Proposition 3.2), ``"uniform"``, or an array
        of shape (j,) of non-negative numbers summing to 1.
    engine: ``"auto"``, ``"explicit"`` (forms B and P-bar) or ``"matrix-free"`` (O(j) memory).
    memory_limit: refuse requests estimated above this (bytes, or text such as ``"8G"``);
        default: the machine's available memory. A refusal raises ``MemoryError`` with the
        estimate, before anything is allocated.
    threads: threads of the matrix-free engine (default: the library's choice).
    aux_delay: n with 0 <= n <= delay to also compute the auxiliary-delay objects of
        ``bpql verify --aux-delay n`` (a critic on the n-delayed augmented state; explicit
        engine only): the result's ``aux`` and the document's ``aux_delay`` object. n = 0 gives
        the beta values, n = delay the augmented values. aux_dense_limit: the largest j_n for
        which its (dense) contraction numbers are computed (``--aux-dense-limit``).

    Returns a ``VerifyResult``. Bad input raises ``ValueError`` naming the entry. The GIL is
    released while the library computes.
    """
    if not isinstance(mdp, Mdp):
        raise TypeError("mdp: expected a bpql.Mdp")
    args = _bpql._VerifyArguments()
    args.delay = _args.integer(delay, "delay", low=0, high=2**31 - 1)
    args.alpha = _args.real(alpha, "alpha", low=0.0)
    args.engine = _args.text(engine, "engine")
    args.memory_limit_bytes = _args.byte_count(memory_limit)
    if aux_delay is not None:
        n = _args.integer(aux_delay, "aux_delay")
        if not 0 <= n <= args.delay:
            raise ValueError(f"aux_delay: {n} is not in 0..{args.delay} (0 <= n <= delay)")
        args.aux_delay = n
        args.aux_dense_limit = _args.integer(aux_dense_limit, "aux_dense_limit", low=0, high=2**31 - 1)
    if threads is not None:
        args.threads = _args.integer(threads, "threads", low=1, high=64)
    policy_array = None
    if isinstance(policy, str):
        match = _SOFTMAX.match(_args.text(policy, "policy"))
        if policy == "uniform":
            args.policy_name = "uniform"
        elif match:
            args.policy_name = "softmax"
            args.softmax_seed = int(match.group(1))
            try:
                args.softmax_temperature = float(match.group(2))
            except ValueError:
                raise ValueError(f"policy: '{policy}' has no number as temperature") from None
        else:
            raise ValueError(f"policy: '{policy}' is not uniform, softmax:SEED:TEMP or an array")
    else:
        policy_array = _np.asarray(policy, dtype=float)
    weights_array = None
    if isinstance(weights, str):
        if _args.text(weights, "weights") not in ("stationary", "uniform"):
            raise ValueError(f"weights: '{weights}' is not stationary, uniform or an array")
        args.weights_name = weights
    else:
        args.weights_name = "array"
        weights_array = _np.asarray(weights, dtype=float)
    return VerifyResult(_bpql._verify(mdp._mdp, args, policy_array, weights_array))


class _Operators:
    """The matrix-free operators of one (MDP, delay, policy) as
    ``scipy.sparse.linalg.LinearOperator``s: ``chain`` (P-bar_pi, j x j), ``chain_T``,
    ``belief`` (B, j x n) and ``belief_T`` (B^T, n x j). Nothing j x j or j x n is stored."""

    def __init__(self, mdp, delay, policy):
        from scipy.sparse.linalg import LinearOperator
        self._core = _bpql._Operators(mdp._mdp, _args.integer(delay, "delay", low=1), _np.asarray(policy, dtype=float))
        j, n = self._core.size, self._core.num_states
        core = self._core
        vec = lambda f: (lambda x: f(_np.ascontiguousarray(_np.ravel(x), dtype=float)))
        self.chain = LinearOperator((j, j), matvec=vec(core.chain), rmatvec=vec(core.chain_transpose), dtype=float)
        self.chain_T = self.chain.T
        self.belief = LinearOperator((j, n), matvec=vec(core.belief), rmatvec=vec(core.belief_transpose), dtype=float)
        self.belief_T = self.belief.T


def operators(mdp, delay, policy="uniform"):
    """P-bar_pi, its transpose, B and B^T of (mdp, delay >= 1, policy) as LinearOperators
    (attributes ``chain``, ``chain_T``, ``belief``, ``belief_T``), for users' own solvers.
    ``policy`` as in ``verify`` (a name or a (j, m) array)."""
    if isinstance(policy, str):
        match = _SOFTMAX.match(policy)
        if policy == "uniform":
            policy = uniform_policy(mdp, delay)
        elif match:
            policy = softmax_policy(mdp, delay, int(match.group(1)), float(match.group(2)))
        else:
            raise ValueError(f"policy: '{policy}' is not uniform, softmax:SEED:TEMP or an array")
    return _Operators(mdp, delay, policy)


# ---------------------------------------------------------------------------------------------
# The deep side's environments, with Gymnasium's API.

class Box:
    """A box of real vectors (Gymnasium's ``Box`` when gymnasium is not installed):
    ``shape``, ``dtype``, ``low``, ``high``; ``sample()`` and ``contains(x)``."""

    def __init__(self, low, high, shape, dtype=_np.float64, seed=None):
        self.shape = tuple(shape)
        self.dtype = _np.dtype(dtype)
        self.low = _np.broadcast_to(_np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = _np.broadcast_to(_np.asarray(high, dtype=self.dtype), self.shape).copy()
        self._rng = _np.random.default_rng(seed)

    def sample(self):
        """A uniform sample (bounded dimensions) or a standard normal one (unbounded)."""
        finite = _np.isfinite(self.low) & _np.isfinite(self.high)
        x = self._rng.standard_normal(self.shape)
        x[finite] = self._rng.uniform(self.low[finite], self.high[finite])
        return x.astype(self.dtype)

    def contains(self, x):
        """Whether ``x`` has the box's shape and lies within its bounds."""
        x = _np.asarray(x)
        return x.shape == self.shape and bool(_np.all(x >= self.low) and _np.all(x <= self.high))

    def __repr__(self):
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"


class Discrete:
    """Actions 0..n-1 (Gymnasium's ``Discrete`` when gymnasium is not installed)."""

    def __init__(self, n, seed=None):
        self.n = int(n)
        self.shape = ()
        self.dtype = _np.dtype(_np.int64)
        self._rng = _np.random.default_rng(seed)

    def sample(self):
        """A uniform action index."""
        return int(self._rng.integers(self.n))

    def contains(self, x):
        """Whether ``x`` is an integer action index 0..n-1."""
        return isinstance(x, (int, _np.integer)) and 0 <= int(x) < self.n

    def __repr__(self):
        return f"Discrete({self.n})"


def _spaces():
    try:
        import gymnasium.spaces as spaces
        return spaces.Box, spaces.Discrete
    except ImportError:
        return Box, Discrete


def environment_names():
    """Names accepted by ``make``: the classic-control tasks and the MuJoCo tasks."""
    return list(_bpql._environment_names())


class DelayedEnv:
    """A built-in task behind constant observation and action delays, with Gymnasium's API.

    ``reset(seed=None) -> (observation, info)`` starts an episode: the true task is reset and
    the first d = obs_delay + action_delay actions are the task's no-op (Algorithm 1); the
    observation returned is y_0, the first true state. ``step(action) -> (observation, reward,
    terminated, truncated, info)``: ``action`` is the agent's next action c_j, and what comes
    back is the feedback of the transition d steps before it (y_{k+1}, r_k and its flags), as
    the paper's agents receive it. ``info["augmented_state"]`` is the augmented state
    s̄ = (y_{j-d}, c_{j-d}, ..., c_{j-1}) the paper's BPQL critic and Augmented SAC's actor see:
    the latest observation followed by the d actions chosen since, oldest first, in the task's
    action coordinates. With no delay it is the observation itself.
    """

    metadata = {"render_modes": []}
    render_mode = None

    def __init__(self, name, obs_delay=0, action_delay=0, actuator_noise=0.0, model=None, noise_seed=0):
        self._task = _bpql._DelayedTask(_args.text(name, "name"), _args.integer(obs_delay, "obs_delay", low=0, high=2**31 - 1),
                                        _args.integer(action_delay, "action_delay", low=0, high=2**31 - 1),
                                        _args.real(actuator_noise, "actuator_noise", low=0.0),
                                        "" if model is None else _args.text(str(model), "model"),
                                        _args.integer(noise_seed, "noise_seed", low=0))
        box, discrete = _spaces()
        t = self._task
        self.observation_space = box(-_np.inf, _np.inf, shape=(t.observation_dim,), dtype=_np.float64)
        if t.discrete:
            self.action_space = discrete(t.num_actions)
        else:
            self.action_space = box(_np.array(t.action_low), _np.array(t.action_high), shape=(t.action_dim,),
                                    dtype=_np.float64)
        self._episodes = 0
        self._seed = None

    name = property(lambda self: self._task.name, doc="the task's name")
    obs_delay = property(lambda self: self._task.obs_delay, doc="observation delay d_o")
    action_delay = property(lambda self: self._task.action_delay, doc="action delay d_a")
    delay = property(lambda self: self._task.delay, doc="total delay d = d_o + d_a")
    max_episode_steps = property(lambda self: self._task.max_episode_steps, doc="the task's time limit")
    true_return = property(lambda self: self._task.true_return,
                           doc="the true task's return in this episode so far (the blind start's rewards included): "
                               "what the trainer's evaluations report, where the rewards step() returns arrive d "
                               "steps late")

    def reset(self, seed=None, options=None):
        """Starts an episode; with ``seed=None`` the next seed after the last one given."""
        if seed is None:
            seed = 0 if self._seed is None else self._seed + 1
        self._seed = _args.integer(seed, "seed", low=0)
        observation = self._task.reset(self._seed)
        return observation, {"augmented_state": self._task.augmented_state(), "delay": self.delay}

    def step(self, action):
        """One agent step; see the class documentation for what comes back."""
        observation, reward, terminated, truncated = self._task.step(_np.atleast_1d(_np.asarray(action, dtype=float)))
        return observation, reward, terminated, truncated, {"augmented_state": self._task.augmented_state()}

    def close(self):
        """Nothing to release (present for Gymnasium's API)."""

    def __repr__(self):
        return f"bpql.DelayedEnv({self.name!r}, obs_delay={self.obs_delay}, action_delay={self.action_delay})"


def make(name, obs_delay=0, action_delay=0, actuator_noise=0.0, model=None):
    """A built-in task (``environment_names()``; MuJoCo tasks with ``model`` an optional MJCF
    file) behind constant delays, with Gymnasium's reset/step API (see ``DelayedEnv``).
    ``actuator_noise`` is the std of Gaussian noise added to continuous actions."""
    if not getattr(_bpql, "has_deep", False):
        raise RuntimeError("bpql was built without the deep side (BPQL_DEEP=OFF)")
    return DelayedEnv(name, obs_delay, action_delay, actuator_noise, model)


from ._learning import learn, LearnResult  # noqa: E402
__all__ += ["learn", "LearnResult"]

if getattr(_bpql, "has_deep", False):
    from ._training import train, resume, load_agent, TrainedAgent, TrainResult  # noqa: E402
    __all__ += ["train", "resume", "load_agent", "TrainedAgent", "TrainResult"]
