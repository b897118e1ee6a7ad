"""Finite MDPs, the augmented space X x A^d and its policies and belief matrix (``bpql.Mdp``,
``bpql.garnet``, ``bpql.AugmentedSpace``, ...), re-exported by ``bpql``."""

import re as _re

import numpy as _np

from . import _args, _bpql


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


def _policy_spec(policy):
    """A policy named as on the command line: ``("uniform", 0, 1.0)`` or ``("softmax", SEED,
    TEMP)`` for ``softmax:SEED:TEMP``; ``ValueError`` naming it otherwise."""
    match = _SOFTMAX.match(_args.text(policy, "policy"))
    if policy == "uniform":
        return "uniform", 0, 1.0
    if not match:
        raise ValueError(f"policy: '{policy}' is not uniform, softmax:SEED:TEMP or an array")
    try:
        return "softmax", int(match.group(1)), float(match.group(2))
    except ValueError:
        raise ValueError(f"policy: '{policy}' has no number as temperature") from None


def _policy_array(mdp, delay, policy):
    """The (j, m) augmented policy of a name (``_policy_spec``) at this delay."""
    name, seed, temperature = _policy_spec(policy)
    return uniform_policy(mdp, delay) if name == "uniform" else softmax_policy(mdp, delay, seed, temperature)
