"""The tabular learners of ``bpql learn`` from Python: ``learn`` and its ``LearnResult``."""

import io as _io

import numpy as _np

from . import _args, _bpql

__all__ = ["learn", "LearnResult"]


class LearnResult:
    """What ``learn`` returns. ``document``: the ``bpql-learn/1`` dictionary, exactly as
    ``bpql learn --json`` writes it (``to_dict()`` gives it too); ``policy``: the final
    augmented policy, shape (j, m), in the contract's index order; ``beta_q`` (bpql: the
    learned Q_beta, (n, m), NaN where never visited) and ``visits`` (its update counts);
    ``augmented_q`` (augmented learner: its (j, m) table); ``aux_q`` (ad-ql: the learned Q_n,
    (j_n, m), NaN where never visited), ``aux_visits`` (its update counts) and, in evaluation
    mode, ``aux_sampled_q`` (the exact sampled n-critic it is compared with); ``curve``: the learning curve as a
    dict of column arrays (with ``curve=True``; the columns of ``bpql learn --curve``), else
    None. ``return_``, ``optimal_return``, ``uniform_return``: the exact returns from the
    CDMDP's first step."""

    def __init__(self, core):
        self.document = core["document"]
        self.policy = core["policy"]
        self.beta_q = core.get("beta_q")
        self.visits = core.get("visits")
        self.augmented_q = core.get("augmented_q")
        self.aux_q = core.get("aux_q")
        self.aux_visits = core.get("aux_visits")
        self.aux_sampled_q = core.get("aux_sampled_q")
        # Read-only, as VerifyResult's arrays are: a result is a record, not a work array.
        for name in ("policy", "beta_q", "visits", "augmented_q", "aux_q", "aux_visits", "aux_sampled_q"):
            value = getattr(self, name)
            if isinstance(value, _np.ndarray):
                value.flags.writeable = False
        self.curve = None
        if core["curve_csv"]:
            text = core["curve_csv"]
            names = text.splitlines()[0].split(",")
            data = _np.loadtxt(_io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
            self.curve = {name: data[:, i] for i, name in enumerate(names)}
        self.return_ = self.document["return"]
        self.optimal_return = self.document["optimal_return"]
        self.uniform_return = self.document["uniform_return"]

    def to_dict(self):
        """The ``bpql-learn/1`` document."""
        return self.document

    def __repr__(self):
        d = self.document
        return (f"LearnResult({d['algo']}, d={d['delay']}, {d['steps']} steps: return {d['return']:.6f}, "
                f"optimal {d['optimal_return']:.6f})")


def _boolean(value, name):
    if not isinstance(value, (bool, _np.bool_)):
        raise TypeError(f"{name}: expected True or False, got {type(value).__name__}")
    return bool(value)


def learn(mdp, delay=2, algo="bpql", policy=None, steps=200000, seed=0, *, action_delay=0, alpha=0.05,
          auto_alpha=False, target_entropy="auto", alpha_rate=1e-3, step_scale=1.0, step_offset=10.0,
          step_exponent=0.85, policy_rate=0.05, horizon=0, filler="uniform", counted_model=False, exploration=0.0,
          curve=False, curve_points=100, aux_delay=0):
    """Runs a tabular learner in the CDMDP simulator, as ``bpql learn`` does, and compares it
    with the exact answers; returns a ``LearnResult``.

    ``mdp``: a ``bpql.Mdp``; ``delay``: the observation delay (``--delay``), ``action_delay``
    the action delay; the total delay d is their sum. ``algo``: ``bpql``, ``augmented``,
    ``normal``, ``model-based`` or ``ad-ql``. ``policy``: None to learn a policy (control), or a fixed
    policy to evaluate (evaluation mode, bpql and augmented): ``"uniform"``,
    ``"softmax:SEED:TEMP"`` or an array (j, m) over the total delay. ``seed`` seeds the
    learner (and the simulator with seed + 1). The other arguments are ``bpql learn``'s
    options of the same names (``bpql learn --help``): the temperature ``alpha`` (with
    ``auto_alpha`` tuned towards ``target_entropy``, a number or ``"auto"``: 0.5 log m), the critic's step
    sizes ``step_scale * (step_offset / (step_offset + N)) ** step_exponent``, bpql's
    ``policy_rate``, the episode ``horizon`` (0: one stream), the ``filler`` actions
    (``"uniform"`` or an index), ``counted_model`` (model-based), ``exploration``.
    ``curve``: also record the learning curve (``--curve``), of ``curve_points`` rows
    (``--curve-points``). ``aux_delay``: ad-ql's auxiliary delay n in 0..d
    (``bpql learn --algo ad-ql --aux-delay n``; 0 for the other learners).

    Every keyword but ``mdp``, ``policy`` and ``curve`` is a row of ``bpql learn``'s options
    tables (``bpql._bpql._options("learn")``): the command line's default, range and message.

    Errors: ``ValueError`` naming the option; ``MemoryError`` (with the estimate) when the
    exact references would not fit, before anything is allocated; ``RuntimeError`` for a
    non-finite result. Releases the GIL while it runs.
    """
    plain = lambda v: v.item() if isinstance(v, _np.generic) else v
    keywords = {key: plain(value) for key, value in dict(
        delay=delay, algo=algo, seed=seed, curve_points=curve_points, action_delay=action_delay, steps=steps,
        alpha=alpha, auto_alpha=auto_alpha, target_entropy=target_entropy, alpha_rate=alpha_rate,
        step_scale=step_scale, step_offset=step_offset, step_exponent=step_exponent, policy_rate=policy_rate,
        horizon=horizon, filler=filler, counted_model=counted_model, exploration=exploration,
        aux_delay=aux_delay).items()}
    for key in ("auto_alpha", "counted_model"):
        keywords[key] = _boolean(keywords[key], key)
    curve = _boolean(curve, "curve")
    if not isinstance(keywords["filler"], str):
        keywords["filler"] = str(_args.integer(keywords["filler"], "filler", low=0))
    total = _bpql._learn_total_delay(keywords)
    if isinstance(policy, str):
        from ._mdp import _policy_array  # the same specs as verify's
        _bpql._check_learn_size(mdp._mdp, total)
        policy = _policy_array(mdp, total, policy)
    elif policy is not None:
        policy = _np.asarray(policy, dtype=float)
    return LearnResult(_bpql._learn(mdp._mdp, keywords, curve, policy))
