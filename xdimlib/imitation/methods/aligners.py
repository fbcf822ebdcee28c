"""Aligners: a term of the discriminator's loss that pulls SA's and TA's features together, DANN (eq. (9)–(11)) or
MMD."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from .base import Aligner, Context, grad_reverse, mlp


def mmd2(x: torch.Tensor, y: torch.Tensor, width: float = 1.0) -> torch.Tensor:
    """Biased MMD² between samples x (n, d) and y (m, d) with a Gaussian kernel exp(−‖·‖²/(2 width²))."""
    def k(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return torch.exp(-torch.cdist(a, b).pow(2) / (2 * width**2))
    return k(x, x).mean() + k(y, y).mean() - 2 * k(x, y).mean()


class Dann(Aligner):
    """Eq. (9)–(11): a domain classifier (SA is domain 0, TA domain 1) behind the gradient reversal layer."""

    name, label, stats = "dann", "DANN", ("domain_loss",)

    def __init__(self, feat_dim: int, context: Context):
        super().__init__(feat_dim, context)
        self.domain = mlp(feat_dim, context.disc.hidden, 1)

    def loss(self, z_sa: torch.Tensor, z_ta: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        w = self.context.disc.dann_weight
        d_sa = self.domain(grad_reverse(z_sa, w)).squeeze(-1)
        d_ta = self.domain(grad_reverse(z_ta, w)).squeeze(-1)
        domain = (F.binary_cross_entropy_with_logits(d_sa, torch.zeros_like(d_sa))
                  + F.binary_cross_entropy_with_logits(d_ta, torch.ones_like(d_ta)))
        return domain, {"domain_loss": domain.item()}


class Mmd(Aligner):
    """MMD² (Gaussian kernel of width ``disc.mmd_width``) between SA's and TA's features, weighted."""

    name, label, stats = "mmd", "MMD", ("mmd",)

    def loss(self, z_sa: torch.Tensor, z_ta: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        m = mmd2(z_sa, z_ta, self.context.disc.mmd_width)
        return self.context.disc.mmd_weight * m, {"mmd": m.item()}
