"""``bpql.verify`` and its result, and the operators of one (MDP, delay, policy)
(``bpql.operators``), re-exported by ``bpql``."""

import numpy as _np

from . import _args, _bpql
from ._mdp import Mdp, _policy_array, _policy_spec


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


def _plain(value):
    """A numpy scalar as the Python number it holds (the options table reads Python's)."""
    return value.item() if isinstance(value, _np.generic) else value


def verify(mdp, delay=2, policy="softmax:1:1", alpha=0.0, weights="stationary", engine="auto", memory_limit=None,
           threads=None, aux_delay=None, aux_dense_limit=2000, **settings):
    """Every exact quantity of the constant-delay MDP (mdp, delay) under an augmented policy.

    The keywords are the settings of ``bpql verify`` (the same options table: names with
    ``_`` for ``-``, defaults, ranges and messages; ``bpql._bpql._options("verify")`` lists
    them), so the same call in both doors gives the same document.

    mdp: an ``Mdp``. delay: d >= 0 (the observation delay; d = 0 is the plain MDP; default 2).
    policy: ``"uniform"``, ``"softmax:SEED:TEMP"`` (the CLI's random policy; default
        ``"softmax:1:1"``), or an array of shape (j, m) in the contract's augmented index
        order, rows summing to 1.
    alpha: soft-evaluation temperature >= 0 (0: ordinary evaluation).
    weights: ``"stationary"`` (the hypothesis of Proposition 3.2), ``"uniform"``, a file of
        weights (as ``--weights FILE``), or an array of shape (j,) of non-negative numbers
        summing to 1.
    engine: ``"auto"``, ``"explicit"`` (forms B and P-bar) or ``"matrix-free"`` (O(j) memory).
    memory_limit: refuse requests estimated above this (bytes, or text such as ``"8G"``);
        default: the machine's available memory. A refusal raises ``MemoryError`` with the
        estimate, before anything is allocated.
    threads: threads of the matrix-free engine, ``"auto"`` or a count (default:
        OMP_NUM_THREADS when set, auto otherwise).
    aux_delay: n with 0 <= n <= delay to also compute the auxiliary-delay objects of
        ``bpql verify --aux-delay n`` (a critic on the n-delayed augmented state; explicit
        engine only): the result's ``aux`` and the document's ``aux_delay`` object. n = 0 gives
        the beta values, n = delay the augmented values. aux_dense_limit: the largest j_n for
        which its (dense) contraction numbers are computed (``--aux-dense-limit``).
    settings: the other settings of ``bpql verify``: ``method``, ``direct_limit``,
        ``explicit_limit``, ``krylov_tolerance``, ``modulus_iterations``, ``tolerance``,
        ``max_iterations``.

    Returns a ``VerifyResult``. Bad input raises ``ValueError`` (or ``TypeError``) with the
    command line's message, the option named as the keyword. The GIL is released while the
    library computes.
    """
    if not isinstance(mdp, Mdp):
        raise TypeError("mdp: expected a bpql.Mdp")
    keywords = dict(delay=delay, alpha=alpha, engine=engine, memory_limit=memory_limit, threads=threads,
                    aux_delay=aux_delay, aux_dense_limit=aux_dense_limit, **settings)
    keywords = {key: _plain(value) for key, value in keywords.items()}
    name = _bpql._PolicyName()
    policy_array = None
    if isinstance(policy, str):
        name.name, seed, temperature = _policy_spec(policy)
        if name.name == "softmax":
            name.seed, name.temperature = seed, temperature
    else:
        policy_array = _np.asarray(policy, dtype=float)
    weights_array = None
    if isinstance(weights, str):
        keywords["weights"] = weights
    else:
        weights_array = _np.asarray(weights, dtype=float)
    return VerifyResult(_bpql._verify(mdp._mdp, keywords, name, policy_array, weights_array))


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
        policy = _policy_array(mdp, delay, policy)
    return _Operators(mdp, delay, policy)


# ---------------------------------------------------------------------------------------------
# The deep side's environments, with Gymnasium's API.
