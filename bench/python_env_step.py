#!/usr/bin/env python3
"""What a Python environment costs the C++ trainer per step, against a built-in task.

Three tasks with the same dynamics (Gymnasium's Pendulum-v1): the built-in "pendulum"; the
same task seen only through Python (bpql.make, wrapped in a Python class: the cost of the
trainer calling Python, the task itself in C++); and Pendulum written in numpy (a user's
own environment: the call plus numpy's per-step overhead). Two protocols: warm-up only
(random actions, no gradient step: the environment's share alone) and the paper's protocol
(one update of the 256x256 networks per step, after the warm-up). Runs alternate between the
tasks so a change of the machine's speed hits all; prints the median seconds per 1000 steps,
the extra microseconds per step against the built-in task, and the ratio.

usage: python3 bench/python_env_step.py [--steps 20000]
       [--update-steps 3000] [--repeats 3]
(with bpql installed for that python3: bash scripts/quickstart.sh or pip install .; or, after a
CMake build, PYTHONPATH=build/python python3, the build's module being for the python3 CMake found)
"""
import argparse
import statistics
import sys
import time

import numpy as np

import bpql


class BuiltInThroughPython:
    """The built-in pendulum, called from Python."""

    def __init__(self):
        self._env = bpql.make("pendulum")
        self.observation_space = self._env.observation_space
        self.action_space = self._env.action_space
        self.max_episode_steps = 200

    def reset(self, seed=None, options=None):
        return self._env.reset(seed=seed)

    def step(self, action):
        return self._env.step(action)

    def __deepcopy__(self, memo):
        return BuiltInThroughPython()


class NumpyPendulum:
    """Pendulum-v1 in numpy."""

    max_episode_steps = 200

    def __init__(self):
        self.observation_space = bpql.Box(-np.inf, np.inf, shape=(3,))
        self.action_space = bpql.Box(-2.0, 2.0, shape=(1,))
        self._rng = np.random.default_rng()
        self._th = self._thdot = 0.0

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._th, self._thdot = self._rng.uniform([-np.pi, -1.0], [np.pi, 1.0])
        return np.array([np.cos(self._th), np.sin(self._th), self._thdot]), {}

    def step(self, action):
        u = min(max(float(action[0]), -2.0), 2.0)
        th, thdot = self._th, self._thdot
        angle = (th + np.pi) % (2 * np.pi) - np.pi
        cost = angle ** 2 + 0.1 * thdot ** 2 + 0.001 * u ** 2
        thdot = min(max(thdot + (15.0 * np.sin(th) + 3.0 * u) * 0.05, -8.0), 8.0)
        self._th, self._thdot = th + thdot * 0.05, thdot
        return np.array([np.cos(self._th), np.sin(self._th), thdot]), -cost, False, False, {}


def run(env, steps, updates):
    settings = dict(steps=steps, obs_delay=3, eval_every=0, eval_episodes=1, log_every=steps)
    if updates:
        settings.update(warmup=1000, update_after=1000, update_every=50)
    else:
        settings.update(warmup=steps, update_after=steps)
    start = time.perf_counter()
    bpql.train(env, **settings)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--update-steps", type=int, default=3000, help="steps of the protocol with updates")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    tasks = [("built-in pendulum", "pendulum"), ("built-in through Python", BuiltInThroughPython),
             ("numpy pendulum", NumpyPendulum)]
    for updates in (False, True):
        steps = args.update_steps if updates else args.steps
        times = {name: [] for name, _ in tasks}
        for _ in range(args.repeats):
            for name, env in tasks:
                times[name].append(run(env, steps, updates))
        base = statistics.median(times[tasks[0][0]])
        print(f"\n{'paper protocol (updates)' if updates else 'warm-up only (no updates)'}, {steps} steps, "
              f"d = 3, median of {args.repeats}:")
        for name, _ in tasks:
            t = statistics.median(times[name])
            extra = (t - base) / steps * 1e6
            print(f"  {name:26s} {1000 * t / steps:8.3f} s/1000 steps   {extra:+8.1f} us/step   x{t / base:.2f}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
