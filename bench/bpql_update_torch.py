#!/usr/bin/env python3
"""One BPQL update in PyTorch, at the sizes of bench/deep_update.cpp, for a side-by-side rate.

Batch 256, 256x256 actor (augmented state 17 + 9*6 = 71 -> mean and log std of 6 actions) and
twin beta critics (state 17 + action 6 -> 1) with target copies; critic step, actor step,
temperature step and Polyak update, as in the paper's Appendix D. Prints updates/s.

    python3 bench/bpql_update_torch.py [--threads 2] [--seconds 10]
"""
import argparse
import math
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

OBS, ACT, DELAY, HIDDEN, BATCH = 17, 6, 9, 256, 256
AUG = OBS + DELAY * ACT


def mlp(inp, out):
    return nn.Sequential(nn.Linear(inp, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, HIDDEN), nn.ReLU(),
                         nn.Linear(HIDDEN, out))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    actor = mlp(AUG, 2 * ACT)
    q1, q2 = mlp(OBS + ACT, 1), mlp(OBS + ACT, 1)
    q1_t, q2_t = mlp(OBS + ACT, 1), mlp(OBS + ACT, 1)
    q1_t.load_state_dict(q1.state_dict())
    q2_t.load_state_dict(q2.state_dict())
    for p in list(q1_t.parameters()) + list(q2_t.parameters()):
        p.requires_grad_(False)
    log_alpha = torch.zeros(1, requires_grad=True)
    opt_actor = torch.optim.Adam(actor.parameters(), lr=3e-4)
    opt_critic = torch.optim.Adam(list(q1.parameters()) + list(q2.parameters()), lr=3e-4)
    opt_alpha = torch.optim.Adam([log_alpha], lr=3e-4)
    gamma, polyak, target_entropy = 0.99, 0.995, -float(ACT)

    n = 10000  # replay memory of random tuples
    mem = {"aug": torch.randn(n, AUG), "s": torch.randn(n, OBS), "a": torch.rand(n, ACT) * 2 - 1,
           "r": torch.randn(n, 1), "aug2": torch.randn(n, AUG), "s2": torch.randn(n, OBS), "d": torch.zeros(n, 1)}

    def sample_action(aug):
        out = actor(aug)
        mu, log_std = out[:, :ACT], out[:, ACT:].clamp(-20, 2)
        u = mu + log_std.exp() * torch.randn_like(mu)
        t = torch.tanh(u)
        logp = (-0.5 * ((u - mu) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(1, keepdim=True)
        logp = logp - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(1, keepdim=True)
        return t, logp

    def update():
        idx = torch.randint(0, n, (BATCH,))
        aug, s, a, r, aug2, s2, d = (mem[k][idx] for k in ("aug", "s", "a", "r", "aug2", "s2", "d"))
        alpha = log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = sample_action(aug2)
            x2 = torch.cat([s2, a2], 1)
            y = r + gamma * (1 - d) * (torch.min(q1_t(x2), q2_t(x2)) - alpha * logp2)
        x = torch.cat([s, a], 1)
        critic_loss = 0.5 * ((q1(x) - y) ** 2).mean() + 0.5 * ((q2(x) - y) ** 2).mean()
        opt_critic.zero_grad(set_to_none=True)
        critic_loss.backward()
        opt_critic.step()
        for p in list(q1.parameters()) + list(q2.parameters()):
            p.requires_grad_(False)
        a_new, logp = sample_action(aug)
        xn = torch.cat([s, a_new], 1)
        actor_loss = (alpha * logp - torch.min(q1(xn), q2(xn))).mean()
        opt_actor.zero_grad(set_to_none=True)
        actor_loss.backward()
        opt_actor.step()
        for p in list(q1.parameters()) + list(q2.parameters()):
            p.requires_grad_(True)
        alpha_loss = -(log_alpha * (logp.detach() + target_entropy)).mean()
        opt_alpha.zero_grad(set_to_none=True)
        alpha_loss.backward()
        opt_alpha.step()
        with torch.no_grad():
            for net, tgt in ((q1, q1_t), (q2, q2_t)):
                for p, pt in zip(net.parameters(), tgt.parameters()):
                    pt.mul_(polyak).add_(p, alpha=1 - polyak)

    for _ in range(20):
        update()
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < args.seconds:
        update()
        count += 1
    rate = count / (time.perf_counter() - start)
    print(f"pytorch {torch.__version__} threads={args.threads}: {rate:.1f} updates/s")


if __name__ == "__main__":
    main()
