"""Cross-dimension adversarial imitation (paper sections III–V, eq. (1)–(11), (16)–(17), Fig. 3).

Three streams: the source expert's demonstrations D_SE (L joints), a source agent π_SA (L joints)
and a target agent π_TA (M ≤ L joints), both PPO learners trained concurrently. A feature
extractor maps states to features; the discriminator works on features and is trained to tell
SE from SA only. TA has no expert: it is rewarded through the same discriminator or reward on
its own features. One loop serves every method; the method string picks

* the imitation algorithm: ``gail`` (eq. (1)) or ``airl`` (eq. (3), (4));
* the feature extractor: ``shaping`` (one f_η shared by SE, SA and TA, TA states shaped to L
  joints by eq. (8)), ``cca`` or ``ae`` (separate extractors for the L and M bodies, fitted on
  time-aligned SA/TA pairs), or ``common`` (beyond the paper: f_η sees only the joint-independent
  dims of ``StateLayout``);
* an optional alignment for ``shaping``: ``dann`` (eq. (9)–(11)) or ``mmd``.

Conventions. Discriminator logits are "expert is one": D = σ(logit). Both algorithms are
state-only (r* depends on states only, paper section IV):

* GAIL: logit = g(z_{t+1}), the features of the state the action reached.
* AIRL: logit = f − log π_SA(a|s) with f = r_φ(z_t) + γ V_ψ(z_{t+1}) − V_ψ(z_t) (eq. (4)).

Rewards (paper section V): SA gets −log(1 − D) = softplus(logit) in both algorithms (the paper's
choice; AIRL codes often use f − log π, but SA only generates the discriminator's negatives here,
and the paper's rule keeps GAIL and AIRL comparable). TA gets −log(1 − D) on its own features
under GAIL and r_φ(z_{t+1}) under AIRL. An optional action prior adds −c·Σa² to both.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .envs import BatchedReacherEnv, StateLayout, check_num_joints
from .ppo import PPO, PPOConfig, Rollout
from .shaping import SlotSpec, StateShaper, ValueSpec, check_value, resolve_slots

ALGORITHMS = ("gail", "airl")
EXTRACTORS = ("shaping", "cca", "ae", "common")
ALIGNMENTS = ("dann", "mmd")


def parse_method(method: str) -> tuple[str, str, str | None]:
    """'airl+shaping+dann' → ('airl', 'shaping', 'dann'); names the bad part of a bad method."""
    parts = method.split("+") if isinstance(method, str) else []
    known = [f"{a}+{e}" for a in ALGORITHMS for e in EXTRACTORS] + [
        f"{a}+shaping+{u}" for a in ALGORITHMS for u in ALIGNMENTS]
    if len(parts) not in (2, 3) or parts[0] not in ALGORITHMS or parts[1] not in EXTRACTORS or (
            len(parts) == 3 and (parts[1] != "shaping" or parts[2] not in ALIGNMENTS)):
        raise ValueError(f"unknown method {method!r}; known methods: {', '.join(known)}")
    return parts[0], parts[1], parts[2] if len(parts) == 3 else None


@dataclasses.dataclass(frozen=True)
class DiscConfig:
    """Discriminator, reward and feature-extractor settings (the paper's sizes where it gives them)."""

    hidden: int = 32
    """Width of f_η, r_φ, V_ψ, the GAIL head and the domain classifier: two FC layers, ReLU (paper)."""
    learning_rate: float = 3e-4
    """Adam step size of all discriminator-side networks."""
    steps: int = 4
    """Discriminator minibatch steps per iteration."""
    batch_size: int = 800
    """SE and SA samples per discriminator step (each)."""
    dann_weight: float = 1.0
    """λ of eq. (9) (paper: 1)."""
    mmd_weight: float = 1.0
    """Weight of the MMD penalty between SA and TA features."""
    mmd_width: float = 1.0
    """Gaussian kernel width of MMD (paper: 1)."""
    ae_steps: int = 4
    """Autoencoder minibatch steps per iteration (the ae extractor)."""
    cca_reg: float = 1e-3
    """Ridge added to the covariances before CCA."""


@dataclasses.dataclass(frozen=True)
class AILConfig:
    """One cross-dimension imitation run."""

    method: str = "airl+shaping"
    """Algorithm + extractor [+ alignment], e.g. 'gail+shaping+mmd', 'airl+cca', 'airl+ae', 'gail+common'."""
    expert_joints: int = 3
    """L: joints of the source expert and source agent."""
    agent_joints: int = 2
    """M ≤ L: joints of the target agent (M = L is same-dimension imitation)."""
    insert_slot: SlotSpec = 1
    """Where state shaping inserts v: a joint slot (1-based), a tuple of L − M slots, or 'random'."""
    insert_value: ValueSpec = 0.0
    """What state shaping inserts: a number, 'fixed-random' (U(0,1) once per run) or 'random' (per state)."""
    attention: bool = False
    """Learn the attention vector b of eq. (16)–(17); f_η sees softmax(b) ⊙ s."""
    action_prior: float = 0.0
    """c of the optional −c·Σa² added to the learned rewards (0: pure imitation, paper-faithful)."""
    steps: int = 1_500_000
    """Env steps per agent (SA and TA each)."""
    seed: int = 0
    ppo: PPOConfig = PPOConfig()
    disc: DiscConfig = DiscConfig()

    @property
    def algorithm(self) -> str:
        return parse_method(self.method)[0]

    @property
    def extractor(self) -> str:
        return parse_method(self.method)[1]

    @property
    def alignment(self) -> str | None:
        return parse_method(self.method)[2]

    def validate(self) -> None:
        """Fail before any training, naming the field."""
        _, extractor, _ = parse_method(self.method)
        L = check_num_joints(self.expert_joints, "expert_joints")
        M = check_num_joints(self.agent_joints, "agent_joints")
        if M > L:
            raise ValueError(f"agent_joints={M} must not exceed expert_joints={L}")
        resolve_slots(self.insert_slot, L, M)
        check_value(self.insert_value)
        if not isinstance(self.steps, int) or self.steps <= 0:
            raise ValueError(f"steps must be a positive integer budget, got {self.steps!r}")
        if self.attention and extractor not in ("shaping", "common"):
            raise ValueError(f"attention needs a shared extractor (shaping or common), not {extractor!r}")
        if not (isinstance(self.action_prior, (int, float)) and math.isfinite(self.action_prior)
                and self.action_prior >= 0):
            raise ValueError(f"action_prior must be a finite number ≥ 0, got {self.action_prior!r}")
        if extractor in ("cca", "ae") and self.ppo.num_envs < 2:
            raise ValueError(f"{extractor} needs time-aligned SA/TA pairs: ppo.num_envs must be ≥ 2")
        self.ppo.validate()

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["insert_slot"] = list(d["insert_slot"]) if isinstance(d["insert_slot"], tuple) else d["insert_slot"]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "AILConfig":
        slot = d["insert_slot"]
        return cls(**{**d, "insert_slot": tuple(slot) if isinstance(slot, list) else slot,
                      "ppo": PPOConfig(**d["ppo"]), "disc": DiscConfig(**d["disc"])})


# --- pure pieces ---------------------------------------------------------------------------------


class GradReverse(torch.autograd.Function):
    """Eq. (10)–(11): R(x) = x forward, dR/dx = −I backward (scaled by λ)."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: float) -> torch.Tensor:
        ctx.weight = weight
        return x.view_as(x)

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        return -ctx.weight * grad, None


def grad_reverse(x: torch.Tensor, weight: float = 1.0) -> torch.Tensor:
    return GradReverse.apply(x, weight)


def mmd2(x: torch.Tensor, y: torch.Tensor, width: float = 1.0) -> torch.Tensor:
    """Biased MMD² between samples x (n, d) and y (m, d) with a Gaussian kernel exp(−‖·‖²/(2 width²))."""
    def k(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return torch.exp(-torch.cdist(a, b).pow(2) / (2 * width**2))
    return k(x, x).mean() + k(y, y).mean() - 2 * k(x, y).mean()


def cca(x: np.ndarray, y: np.ndarray, k: int, reg: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Canonical correlation analysis: projections Wx (dx, k), Wy (dy, k) and the k correlations.

    Maximises corr(x Wx, y Wy) direction by direction on centred data, with ``reg`` added to the
    covariances (so constant dims, like the reacher's z, do no harm).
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


def airl_logit(r_t: torch.Tensor, v_t: torch.Tensor, v_next: torch.Tensor, log_pi: torch.Tensor,
               gamma: float) -> torch.Tensor:
    """Eq. (3)–(4): D = exp(f) / (exp(f) + π(a|s)) ⇔ logit(D) = f − log π, f = r + γ V(s') − V(s)."""
    return r_t + gamma * v_next - v_t - log_pi


def mlp(inp: int, hidden: int, out: int) -> nn.Sequential:
    """Two FC layers of ``hidden`` with ReLU (paper), then a linear output (none if out == 0)."""
    layers: list[nn.Module] = [nn.Linear(inp, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()]
    return nn.Sequential(*layers, nn.Linear(hidden, out)) if out else nn.Sequential(*layers)


class Normalizer(nn.Module):
    """Fixed per-dim standardisation by the statistics of a reference batch (std floored at 0.01)."""

    def __init__(self, dim: int, data: np.ndarray | None = None):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))
        self.register_buffer("fitted", torch.tensor(False))
        if data is not None:
            self.fit(data)

    def fit(self, data: np.ndarray) -> None:
        flat = torch.as_tensor(data.reshape(-1, data.shape[-1]), dtype=torch.float32)
        self.mean.copy_(flat.mean(0))
        self.std.copy_(flat.std(0).clamp_min(1e-2))
        self.fitted.fill_(True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


# --- the discriminator side ------------------------------------------------------------------------


class Discriminator(nn.Module):
    """Feature extractors, the GAIL head or the AIRL r_φ/V_ψ, and the DANN domain classifier (Fig. 3)."""

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__()
        c, h = config.disc, config.disc.hidden
        self.config = config
        L, M = config.expert_joints, config.agent_joints
        self.source_layout, self.target_layout = StateLayout(L), StateLayout(M)
        extractor = config.extractor
        demos_obs = demos_obs.reshape(-1, demos_obs.shape[-1])
        if extractor == "common":
            self.norm_s = Normalizer(len(self.source_layout.common), demos_obs[:, self.source_layout.common])
            in_dim = len(self.source_layout.common)
        else:
            self.norm_s = Normalizer(self.source_layout.dim, demos_obs)
            in_dim = self.source_layout.dim
        # TA's own layout (separate extractors): fitted on TA's first rollout by the trainer
        self.norm_t = Normalizer(self.target_layout.dim)
        self.attention = nn.Parameter(torch.zeros(in_dim)) if config.attention else None
        if extractor in ("shaping", "common"):
            self.f_eta = mlp(in_dim, h, 0)
            feat = h
        elif extractor == "cca":
            feat = self.target_layout.dim if M < L else self.source_layout.dim
            self.register_buffer("w_s", torch.zeros(self.source_layout.dim, feat))
            self.register_buffer("w_t", torch.zeros(self.target_layout.dim, feat))
        else:  # ae
            feat = h
            self.enc_s, self.dec_s = mlp(self.source_layout.dim, h, h), mlp(h, h, self.source_layout.dim)
            self.enc_t, self.dec_t = mlp(self.target_layout.dim, h, h), mlp(h, h, self.target_layout.dim)
        if config.algorithm == "gail":
            self.head = mlp(feat, h, 1)
        else:
            self.r_phi, self.v_psi = mlp(feat, h, 1), mlp(feat, h, 1)
        if config.alignment == "dann":
            self.domain = mlp(feat, h, 1)
        disc_params = [p for n, p in self.named_parameters() if not n.startswith(("enc_", "dec_"))]
        self.optimizer = torch.optim.Adam(disc_params, lr=c.learning_rate)
        self.ae_optimizer = (torch.optim.Adam([p for n, p in self.named_parameters() if n.startswith(("enc_", "dec_"))],
                                              lr=c.learning_rate) if extractor == "ae" else None)

    def attention_weights(self) -> np.ndarray | None:
        """softmax(b) of eq. (16)–(17), or None when attention is off."""
        return None if self.attention is None else torch.softmax(self.attention.detach(), 0).numpy()

    def features(self, s: torch.Tensor, source: bool) -> torch.Tensor:
        """z = f(s): ``source`` states are L-joint (SE, SA, or TA after shaping); else raw M-joint TA states."""
        extractor = self.config.extractor
        if extractor in ("shaping", "common"):
            if extractor == "common":  # the joint-independent dims, wherever the layout puts them
                s = s[..., (self.source_layout if source else self.target_layout).common]
            x = self.norm_s(s)
            if self.attention is not None:
                x = torch.softmax(self.attention, 0) * x
            return self.f_eta(x)
        if extractor == "cca":
            return self.norm_s(s) @ self.w_s if source else self.norm_t(s) @ self.w_t
        # ae: the discriminator sees the encoders' features, trained by the autoencoder loss only
        z = self.enc_s(self.norm_s(s)) if source else self.enc_t(self.norm_t(s))
        return z.detach()

    def logits(self, s: torch.Tensor, s_next: torch.Tensor, log_pi: torch.Tensor, source: bool = True) -> torch.Tensor:
        """Logit of D (expert is one) for transitions (s, a, s'); ``log_pi`` = log π_SA(a|s) (AIRL only)."""
        z_next = self.features(s_next, source)
        if self.config.algorithm == "gail":
            return self.head(z_next).squeeze(-1)
        z = self.features(s, source)
        return airl_logit(self.r_phi(z).squeeze(-1), self.v_psi(z).squeeze(-1), self.v_psi(z_next).squeeze(-1),
                          log_pi, self.config.ppo.gamma)

    def reward(self, s: torch.Tensor, s_next: torch.Tensor, log_pi: torch.Tensor, source: bool, target: bool) -> torch.Tensor:
        """SA: −log(1 − D). TA: −log(1 − D) (GAIL) or r_φ(z_{t+1}) (AIRL)."""
        if target and self.config.algorithm == "airl":
            return self.r_phi(self.features(s_next, source)).squeeze(-1)
        return F.softplus(self.logits(s, s_next, log_pi, source))

    def fit_cca(self, s_sa: np.ndarray, s_ta: np.ndarray) -> float:
        """Refit the CCA projections on time-aligned SA/TA states; returns the mean canonical correlation."""
        xs = self.norm_s(torch.as_tensor(s_sa)).numpy().astype(np.float64)
        xt = self.norm_t(torch.as_tensor(s_ta)).numpy().astype(np.float64)
        w_s, w_t, corr = cca(xs, xt, self.w_s.shape[1], self.config.disc.cca_reg)
        self.w_s.copy_(torch.as_tensor(w_s, dtype=torch.float32))
        self.w_t.copy_(torch.as_tensor(w_t, dtype=torch.float32))
        return float(corr.mean())

    def ae_loss(self, s_sa: torch.Tensor, s_ta: torch.Tensor) -> torch.Tensor:
        """Gupta et al.: both reconstruction errors + ‖z_SA − z_TA‖² on time-aligned pairs."""
        xs, xt = self.norm_s(s_sa), self.norm_t(s_ta)
        zs, zt = self.enc_s(xs), self.enc_t(xt)
        return ((self.dec_s(zs) - xs).pow(2).sum(-1) + (self.dec_t(zt) - xt).pow(2).sum(-1)
                + (zs - zt).pow(2).sum(-1)).mean()


# --- the trainer -----------------------------------------------------------------------------------


def _flat(a: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(a.reshape(-1, a.shape[-1]) if a.ndim == 3 else a.reshape(-1))


class AILTrainer:
    """SA and TA PPO learners and the discriminator; :meth:`iterate` runs one round of all three."""

    def __init__(self, config: AILConfig, demos_obs: np.ndarray, demos_next: np.ndarray, demos_actions: np.ndarray):
        config.validate()
        self.config = config
        L, M, K = config.expert_joints, config.agent_joints, config.ppo.num_envs
        if demos_obs.shape[-1] != StateLayout(L).dim:
            raise ValueError(f"demos have width {demos_obs.shape[-1]}, expected {StateLayout(L).dim} for "
                             f"expert_joints={L}")
        torch.manual_seed(config.seed)
        # Same env seeds for SA and TA: env k of both sees the same targets, so rollouts pair up in time.
        self.sa = PPO(BatchedReacherEnv(K, L), config.ppo, config.seed, config.steps)
        self.ta = PPO(BatchedReacherEnv(K, M), config.ppo, config.seed, config.steps)
        self.shaper = StateShaper(L, M, config.insert_slot, config.insert_value, config.seed)
        self.se_obs, self.se_next = _flat(demos_obs).float(), _flat(demos_next).float()
        self.se_actions = _flat(demos_actions).float()
        self.disc = Discriminator(config, demos_obs)
        self.generator = torch.Generator().manual_seed(config.seed + 1)
        self.iteration = 0

    @property
    def steps(self) -> int:
        return self.ta.steps

    def _ta_inputs(self, rollout: Rollout) -> tuple[torch.Tensor, torch.Tensor, bool]:
        """TA states as the discriminator takes them: shaped to L joints for state shaping, raw otherwise."""
        if self.config.extractor == "shaping":
            return (torch.as_tensor(self.shaper(rollout.obs, rollout.episode)).float(),
                    torch.as_tensor(self.shaper(rollout.next_obs, rollout.episode)).float(), True)
        return torch.as_tensor(rollout.obs), torch.as_tensor(rollout.next_obs), False

    def _update_discriminator(self, sa: Rollout, ta_s: torch.Tensor, ta_next: torch.Tensor,
                              ta_source: bool) -> dict[str, float]:
        c, disc = self.config.disc, self.disc
        sa_s, sa_next = _flat(sa.obs), _flat(sa.next_obs)
        sa_logp = _flat(sa.log_probs)
        airl = self.config.algorithm == "airl"
        se_logp = torch.as_tensor(self.sa.log_prob_of(self.se_obs.numpy(), self.se_actions.numpy())) if airl else None
        ta_s, ta_next = ta_s.reshape(-1, ta_s.shape[-1]), ta_next.reshape(-1, ta_next.shape[-1])
        stats = {"domain_loss": float("nan"), "mmd": float("nan")}
        n_sa, n_se = sa_s.shape[0], self.se_obs.shape[0]
        b = min(c.batch_size, n_sa)
        for _ in range(c.steps):
            i_sa = torch.randint(n_sa, (b,), generator=self.generator)
            i_se = torch.randint(n_se, (b,), generator=self.generator)
            zero = torch.zeros(b)
            logit_se = disc.logits(self.se_obs[i_se], self.se_next[i_se], se_logp[i_se] if airl else zero)
            logit_sa = disc.logits(sa_s[i_sa], sa_next[i_sa], sa_logp[i_sa] if airl else zero)
            loss = (F.binary_cross_entropy_with_logits(logit_se, torch.ones(b))
                    + F.binary_cross_entropy_with_logits(logit_sa, torch.zeros(b)))
            stats.update(disc_loss=loss.item(), acc_expert=float((logit_se > 0).float().mean()),
                         acc_agent=float((logit_sa < 0).float().mean()))
            if self.config.alignment is not None:
                i_ta = torch.randint(ta_next.shape[0], (b,), generator=self.generator)
                z_sa, z_ta = disc.features(sa_next[i_sa], True), disc.features(ta_next[i_ta], ta_source)
                if self.config.alignment == "dann":  # eq. (9): SA is domain 0, TA domain 1, through the GRL
                    d_sa = disc.domain(grad_reverse(z_sa, c.dann_weight)).squeeze(-1)
                    d_ta = disc.domain(grad_reverse(z_ta, c.dann_weight)).squeeze(-1)
                    domain = (F.binary_cross_entropy_with_logits(d_sa, torch.zeros(b))
                              + F.binary_cross_entropy_with_logits(d_ta, torch.ones(b)))
                    loss = loss + domain
                    stats["domain_loss"] = domain.item()
                else:
                    m = mmd2(z_sa, z_ta, c.mmd_width)
                    loss = loss + c.mmd_weight * m
                    stats["mmd"] = m.item()
            if not torch.isfinite(loss):
                raise FloatingPointError(f"non-finite discriminator loss at iteration {self.iteration} "
                                         f"(step {self.steps})")
            disc.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            disc.optimizer.step()
        return stats

    def _fit_separate_extractors(self, sa: Rollout, ta: Rollout) -> dict[str, float]:
        """CCA or the autoencoders on time-aligned pairs: SA and TA env k at step t share the target."""
        s_sa, s_ta = sa.next_obs.reshape(-1, sa.obs.shape[-1]), ta.next_obs.reshape(-1, ta.obs.shape[-1])
        if self.config.extractor == "cca":
            return {"cca_corr": self.disc.fit_cca(s_sa, s_ta)}
        c = self.config.disc
        x_sa, x_ta = torch.as_tensor(s_sa), torch.as_tensor(s_ta)
        b = min(c.batch_size, x_sa.shape[0])
        for _ in range(c.ae_steps):
            i = torch.randint(x_sa.shape[0], (b,), generator=self.generator)
            loss = self.disc.ae_loss(x_sa[i], x_ta[i])
            self.disc.ae_optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.disc.ae_optimizer.step()
        return {"ae_loss": loss.item()}

    def iterate(self) -> dict[str, float]:
        """One round: both agents collect, the discriminator (and separate extractors) update, both agents update."""
        cfg = self.config
        sa, ta = self.sa.collect(), self.ta.collect()
        if not self.disc.norm_t.fitted:
            self.disc.norm_t.fit(ta.obs)
        ta_s, ta_next, ta_source = self._ta_inputs(ta)
        stats = self._fit_separate_extractors(sa, ta) if cfg.extractor in ("cca", "ae") else {}
        stats.update(self._update_discriminator(sa, ta_s, ta_next, ta_source))
        with torch.no_grad():
            shape = sa.env_rewards.shape
            r_sa = self.disc.reward(_flat(sa.obs), _flat(sa.next_obs), _flat(sa.log_probs), True, False)
            r_ta = self.disc.reward(ta_s.reshape(-1, ta_s.shape[-1]), ta_next.reshape(-1, ta_next.shape[-1]),
                                    torch.zeros(ta_s.shape[0] * ta_s.shape[1]), ta_source, True)
            r_sa, r_ta = r_sa.numpy().reshape(shape).astype(np.float64), r_ta.numpy().reshape(shape).astype(np.float64)
        if cfg.action_prior:
            r_sa, r_ta = r_sa + cfg.action_prior * sa.reward_ctrl, r_ta + cfg.action_prior * ta.reward_ctrl
        self.sa.update(sa, r_sa)
        self.ta.update(ta, r_ta)
        self.iteration += 1
        stats.update(step=self.steps, sa_return=sa.mean_episode_return(),
                     ta_return=ta.mean_episode_return(), ta_final_distance=float(ta.distance[-1].mean()),
                     sa_learned_reward=float(r_sa.mean()), ta_learned_reward=float(r_ta.mean()))
        return stats

    def state_dict(self) -> dict:
        return {"sa": self.sa.state_dict(), "ta": self.ta.state_dict(), "disc": self.disc.state_dict(),
                "disc_opt": self.disc.optimizer.state_dict(),
                "ae_opt": self.disc.ae_optimizer.state_dict() if self.disc.ae_optimizer else {},
                "generator": self.generator.get_state(), "iteration": self.iteration,
                "shaper_rng": self.shaper.rng_state()}

    def load_state_dict(self, state: dict) -> None:
        self.sa.load_state_dict(state["sa"])
        self.ta.load_state_dict(state["ta"])
        self.disc.load_state_dict(state["disc"])
        self.disc.optimizer.load_state_dict(state["disc_opt"])
        if self.disc.ae_optimizer:
            self.disc.ae_optimizer.load_state_dict(state["ae_opt"])
        self.generator.set_state(state["generator"])
        self.iteration = int(state["iteration"])
        self.shaper.set_rng_state(state["shaper_rng"])
