"""Gromov-Wasserstein imitation (GWIL: Fickinger et al., ICLR 2022, "Cross-Domain Imitation Learning
via Optimal Transport"): the prior art that needs neither state shaping nor a shared layout.

An agent episode is coupled with an expert episode by the Gromov-Wasserstein coupling T* of their
states, computed from each domain's own distances (Euclidean), with uniform weights and the square
loss (POT's solver). The agent's state i is rewarded with

    r_i = −n Σ_{j,k,l} |C_A(i, k) − C_E(j, l)|² T*_ij T*_kl,

its share of the GW discrepancy (n: the episode's length, so a reward is on a per-state scale; the
rewards of an episode sum to −n·GW²). GW is invariant to isometries of either domain, so it can
recover the expert's behaviour only up to one.
"""

from __future__ import annotations

import numpy as np


def gw_rewards(agent: np.ndarray, expert: np.ndarray) -> np.ndarray:
    """The (n,) pseudo-rewards of an agent episode's states (n, d_A) against an expert episode's (m, d_E)."""
    import ot  # POT (with scipy.stats) takes about a second to import: only GWIL's runs pay it

    c_agent = ot.dist(agent, agent, metric="euclidean")
    c_expert = ot.dist(expert, expert, metric="euclidean")
    p, q = ot.unif(len(agent)), ot.unif(len(expert))
    coupling = ot.gromov.gromov_wasserstein(c_agent, c_expert, p, q, "square_loss")
    const, h_agent, h_expert = ot.gromov.init_matrix(c_agent, c_expert, p, q, "square_loss")
    cost = ot.gromov.tensor_product(const, h_agent, h_expert, coupling)  # Σ_kl |C_A(i,k) − C_E(j,l)|² T_kl
    return -len(agent) * np.sum(cost * coupling, axis=1)
