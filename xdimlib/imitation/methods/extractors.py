"""Feature extractors (paper sections III–IV): state shaping, the common dims, CCA and the autoencoders of Gupta et
al., and each body's own states for GWIL. The gate is in ``gate``."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ...core.seeds import IMITATION_STREAMS, streams
from ...learn.ppo import Rollout
from ...sim.shaping import Array, StateShaper
from .base import AgentName, Context, FeatureExtractor, Normalizer, Sources, flat_states, mlp


class SharedExtractor(FeatureExtractor):
    """One f_η (two FC layers, ReLU) on standardised inputs, optionally weighted by the attention vector
    (eq. (16)–(17): f_η sees softmax(b) ⊙ s). Subclasses choose the input dims of each agent."""

    shared = True

    def __init__(self, context: Context, sources: Sources):
        super().__init__(context, sources)
        dim = len(self.input_names())
        self.norm = Normalizer(dim, self.select(flat_states(sources[context.expert_joints]), "se"))
        self.attention = nn.Parameter(torch.zeros(dim)) if context.attention else None
        self.f_eta = mlp(dim, context.disc.hidden, 0)
        self.out_dim = context.disc.hidden

    def select(self, x: Array, agent: AgentName) -> Array:
        """The dims of an agent's prepared states (numpy or torch) that f_η reads."""
        raise NotImplementedError

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        return self.f_eta(self.attended(self.norm(self.select(x, agent))))

    def attended(self, x: torch.Tensor) -> torch.Tensor:
        """softmax(b) ⊙ x where attention is on (eq. (16)–(17)); x elsewhere."""
        return x if self.attention is None else torch.softmax(self.attention, 0) * x

    def attention_weights(self) -> np.ndarray | None:
        return None if self.attention is None else torch.softmax(self.attention.detach(), 0).numpy()

    def kept(self) -> torch.Tensor:
        """Which of the selected dims f_η reads (bool): every one."""
        return torch.ones(len(self.input_names()), dtype=torch.bool)


class Shaping(SharedExtractor):
    """State shaping (eq. (8), (14)): TA's states get the L-joint layout, then one f_η serves every agent."""

    name, label, shapes = "shaping", "{head}+StateShaping", True

    def __init__(self, context: Context, sources: Sources):
        super().__init__(context, sources)
        self.shaper = StateShaper(context.expert_joints, context.agent_joints, context.insert_slot,
                                  context.insert_value, streams(context.seed, IMITATION_STREAMS)["shaping"],
                                  context.layout_of)

    def select(self, x: Array, agent: AgentName) -> Array:
        return x  # every dim of the L-joint layout

    def prepare(self, obs: np.ndarray, agent: AgentName, episode: np.ndarray | None = None) -> torch.Tensor:
        return torch.as_tensor(self.shaper(obs, episode) if agent == "ta" else obs).float()

    def get_extra_state(self) -> str:
        return self.shaper.rng_state()

    def set_extra_state(self, state: str) -> None:
        self.shaper.set_rng_state(state)


class Common(SharedExtractor):
    """Beyond the paper, told the layout: f_η sees only the joint-independent dims (fingertip and target), wherever
    each body's layout puts them; nothing is inserted."""

    name, label, paper, setting = "common", "{head}+common dims", False, "told"

    def select(self, x: Array, agent: AgentName) -> Array:
        return x[..., self.layout(agent).common]

    def input_names(self) -> list[str]:
        return list(self.expert_layout.COMMON)


def cca(x: np.ndarray, y: np.ndarray, k: int, reg: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Canonical correlation analysis: projections Wx (dx, k), Wy (dy, k) and the k correlations.

    Maximises corr(x Wx, y Wy) direction by direction on centred data, with ``reg`` added to the covariances (so
    constant dims, like the reacher's z, do no harm).
    """
    x, y = x - x.mean(0), y - y.mean(0)
    n = x.shape[0]
    cxx = x.T @ x / n + reg * np.eye(x.shape[1])
    cyy = y.T @ y / n + reg * np.eye(y.shape[1])
    cxy = x.T @ y / n

    def inv_sqrt(c: np.ndarray) -> np.ndarray:
        w, v = np.linalg.eigh(c)
        return v @ np.diag(w ** -0.5) @ v.T

    ix, iy = inv_sqrt(cxx), inv_sqrt(cyy)
    u, s, vt = np.linalg.svd(ix @ cxy @ iy)
    return ix @ u[:, :k], iy @ vt.T[:, :k], s[:k]


def procrustes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The orthogonal R minimising ‖a R − b‖ (orthogonal Procrustes: R = U Vᵀ for aᵀb = U S Vᵀ)."""
    u, _, vt = np.linalg.svd(a.T @ b)
    return u @ vt


class CCA(FeatureExtractor):
    """Separate linear extractors for the two bodies: the canonical directions of SA's and TA's time-aligned next
    states (ridge ``disc.cca_reg``), refitted every iteration as the paper's baselines are. CCA defines its
    directions only up to sign and rotation, so consecutive fits can hand the head a different feature space:
    ``cca_turn`` logs the mean cosine between each direction and its previous fit."""

    name, label, paired = "cca", "{head}+CCA", True

    def __init__(self, context: Context, sources: Sources):
        super().__init__(context, sources)
        L, M = self.expert_layout, self.agent_layout
        self.norm_sa = Normalizer(L.dim, flat_states(sources[context.expert_joints]))
        self.norm_ta = Normalizer(M.dim)
        self.out_dim = M.dim  # M ≤ L: as many canonical directions as the smaller body has dims
        self.register_buffer("w_sa", torch.zeros(L.dim, self.out_dim))
        self.register_buffer("w_ta", torch.zeros(M.dim, self.out_dim))

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        return self.norm_ta(x) @ self.w_ta if agent == "ta" else self.norm_sa(x) @ self.w_sa

    def next_basis(self, xs: np.ndarray, w_sa: np.ndarray, w_ta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The projections to use after a fit on SA states ``xs`` gave ``w_sa``, ``w_ta``: the new ones."""
        return w_sa, w_ta

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        """Fit on this iteration's pairs; reports the mean canonical correlation and the basis turn."""
        first = not self.norm_ta.fitted
        if first:  # TA's standardisation: its first rollout
            self.norm_ta.fit(ta.obs)
        xs = self.norm_sa(torch.as_tensor(flat_states(sa.next_obs))).numpy().astype(np.float64)
        xt = self.norm_ta(torch.as_tensor(flat_states(ta.next_obs))).numpy().astype(np.float64)
        w_sa, w_ta, corr = cca(xs, xt, self.out_dim, self.context.disc.cca_reg)
        if not first:
            w_sa, w_ta = self.next_basis(xs, w_sa, w_ta)
        old = self.w_sa.numpy().astype(np.float64)
        norms = np.linalg.norm(old, axis=0) * np.linalg.norm(w_sa, axis=0)
        turn = float(np.mean(np.sum(old * w_sa, axis=0) / norms)) if not first else float("nan")
        self.w_sa.copy_(torch.as_tensor(w_sa, dtype=torch.float32))
        self.w_ta.copy_(torch.as_tensor(w_ta, dtype=torch.float32))
        return {"cca_corr": float(corr.mean()), "cca_turn": turn}


class AlignedCCA(CCA):
    """Beyond the paper: CCA refitted every iteration, each new basis rotated onto the previous one (orthogonal
    Procrustes on this iteration's SA features), so the head keeps its feature space."""

    name, label, paper = "cca-aligned", "{head}+CCA (aligned refits)", False

    def next_basis(self, xs: np.ndarray, w_sa: np.ndarray, w_ta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = procrustes(xs @ w_sa, xs @ self.w_sa.numpy().astype(np.float64))
        return w_sa @ r, w_ta @ r


class FrozenCCA(CCA):
    """Beyond the paper: CCA fitted once, on the first iteration's pairs, and kept."""

    name, label, paper = "cca-once", "{head}+CCA (fitted once)", False

    def next_basis(self, xs: np.ndarray, w_sa: np.ndarray, w_ta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.w_sa.numpy().astype(np.float64), self.w_ta.numpy().astype(np.float64)


class Autoencoders(FeatureExtractor):
    """Gupta et al.: an autoencoder per body, trained on time-aligned pairs by both reconstruction errors
    + ‖z_SA − z_TA‖²; the discriminator sees the encoders' detached codes."""

    name, label, paired = "ae", "AE [Gupta+] ({head})", True

    def __init__(self, context: Context, sources: Sources):
        super().__init__(context, sources)
        L, M, h = self.expert_layout, self.agent_layout, context.disc.hidden
        self.norm_sa = Normalizer(L.dim, flat_states(sources[context.expert_joints]))
        self.norm_ta = Normalizer(M.dim)
        self.enc_sa, self.dec_sa = mlp(L.dim, h, h), mlp(h, h, L.dim)
        self.enc_ta, self.dec_ta = mlp(M.dim, h, h), mlp(h, h, M.dim)
        self.out_dim = h
        self.optimizer = torch.optim.Adam(self.parameters(), lr=context.disc.learning_rate)

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        z = self.enc_ta(self.norm_ta(x)) if agent == "ta" else self.enc_sa(self.norm_sa(x))
        return z.detach()

    def discriminator_parameters(self) -> list[nn.Parameter]:
        return []  # trained by :meth:`fit` alone

    def loss(self, s_sa: torch.Tensor, s_ta: torch.Tensor) -> torch.Tensor:
        """Both reconstruction errors + ‖z_SA − z_TA‖² on time-aligned pairs."""
        xs, xt = self.norm_sa(s_sa), self.norm_ta(s_ta)
        zs, zt = self.enc_sa(xs), self.enc_ta(xt)
        return ((self.dec_sa(zs) - xs).pow(2).sum(-1) + (self.dec_ta(zt) - xt).pow(2).sum(-1)
                + (zs - zt).pow(2).sum(-1)).mean()

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        if not self.norm_ta.fitted:
            self.norm_ta.fit(ta.obs)
        c = self.context.disc
        x_sa, x_ta = torch.as_tensor(flat_states(sa.next_obs)), torch.as_tensor(flat_states(ta.next_obs))
        b = min(c.batch_size, x_sa.shape[0])
        for _ in range(c.ae_steps):
            i = torch.randint(x_sa.shape[0], (b,), generator=generator)
            loss = self.loss(x_sa[i], x_ta[i])
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
        return {"ae_loss": loss.item()}

    def get_extra_state(self) -> dict:
        return self.optimizer.state_dict()

    def set_extra_state(self, state: dict) -> None:
        self.optimizer.load_state_dict(state)


class Raw(FeatureExtractor):
    """Each body's own standardised states, for a head that compares within each domain only (GWIL): SE's and SA's
    by the demonstrations' statistics, TA's by its first rollout's."""

    name, label, paper, heads = "raw", "{head}", False, ("gwil",)

    def __init__(self, context: Context, sources: Sources):
        super().__init__(context, sources)
        self.norm_sa = Normalizer(self.expert_layout.dim, flat_states(sources[context.expert_joints]))
        self.norm_ta = Normalizer(self.agent_layout.dim)

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        return self.norm_ta(x) if agent == "ta" else self.norm_sa(x)

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        if not self.norm_ta.fitted:
            self.norm_ta.fit(ta.obs)
        return {}
