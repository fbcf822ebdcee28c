"""Heads: the imitation algorithm on features. GAIL (eq. (1)) and AIRL (eq. (3)–(4)), and GWIL, the prior art that
is not adversarial."""

from __future__ import annotations

import numpy as np
import torch

from ..gwil import gw_rewards
from .base import Context, Features, Head, mlp


def airl_logit(r_t: torch.Tensor, v_t: torch.Tensor, v_next: torch.Tensor, log_pi: torch.Tensor,
               gamma: float) -> torch.Tensor:
    """Eq. (3)–(4): D = exp(f) / (exp(f) + π(a|s)) ⇔ logit(D) = f − log π, f = r + γ V(s') − V(s)."""
    return r_t + gamma * v_next - v_t - log_pi


class Gail(Head):
    """Eq. (1), state-only: logit = g(z_{t+1}), the features of the state the action reached."""

    name, label = "gail", "GAIL"

    def __init__(self, feat_dim: int, context: Context):
        super().__init__(feat_dim, context)
        self.g = mlp(feat_dim, context.disc.hidden, 1)

    def logits(self, features: Features, x: torch.Tensor, x_next: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
        return self.g(features(x_next)).squeeze(-1)


class Airl(Head):
    """Eq. (3)–(4): logit = r_φ(z_t) + γ V_ψ(z_{t+1}) − V_ψ(z_t) − log π(a|s); TA is rewarded with r_φ(z_{t+1})."""

    name, label, uses_log_pi = "airl", "AIRL", True

    def __init__(self, feat_dim: int, context: Context):
        super().__init__(feat_dim, context)
        self.r_phi, self.v_psi = mlp(feat_dim, context.disc.hidden, 1), mlp(feat_dim, context.disc.hidden, 1)

    def logits(self, features: Features, x: torch.Tensor, x_next: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
        z_next = features(x_next)
        z = features(x)
        return airl_logit(self.r_phi(z).squeeze(-1), self.v_psi(z).squeeze(-1), self.v_psi(z_next).squeeze(-1),
                          log_pi, self.context.gamma)

    def ta_reward(self, features: Features, x: torch.Tensor, x_next: torch.Tensor) -> torch.Tensor:
        return self.r_phi(features(x_next)).squeeze(-1)


class Gwil(Head):
    """GWIL (Fickinger et al., 2022), the prior art: not adversarial. Each TA episode is rewarded by its
    Gromov-Wasserstein coupling with an expert episode (``gwil.gw_rewards``), each in its own body's standardised
    states; TA episode k of iteration i is paired with demonstration (i·K + k) mod E, so every demonstration is used
    and none is chosen by its reach target."""

    name, label, paper, adversarial, extractors = "gwil", "GWIL [Fickinger+]", False, False, ("raw",)

    def episode_rewards(self, ta: np.ndarray, se: np.ndarray, first: int) -> np.ndarray:
        """(K, T) rewards of TA's K episodes (K, T, D_M) against the expert episodes (E, T, D_L)."""
        return np.stack([gw_rewards(episode, se[(first + k) % len(se)]) for k, episode in enumerate(ta)])
