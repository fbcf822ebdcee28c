"""Method components (paper sections III–V, Fig. 3) and the registry that names them.

A method is a **head** (the imitation algorithm), a **feature extractor** and an optional
**aligner**, written ``head+extractor[+aligner]``, e.g. ``airl+shaping+dann``:

* heads: ``gail`` (eq. (1), state-only: logit = g(z_{t+1})) and ``airl`` (eq. (3)–(4): logit
  = r_φ(z_t) + γ V_ψ(z_{t+1}) − V_ψ(z_t) − log π(a|s)); ``gwil`` (prior art, not adversarial:
  Gromov-Wasserstein rewards of whole episodes, on the ``raw`` extractor);
* extractors map a batch of one agent's states to features: ``shaping`` (one f_η shared by SE,
  SA and TA; TA's states shaped to L joints by eq. (8)), ``common`` (beyond the paper: f_η sees
  only the joint-independent dims; ``first-joints``, a diagnostic, only joints 1..M and the target),
  ``gate``, ``lean-gate``, ``set-gate``, ``match-gate`` and the two-expert ``experts-*-gate`` ones (beyond the
  paper: shaping with a learned gate per dim that closes the dims telling SA, or SE, from TA, or SE from an expert
  of another body),
  ``cca`` and ``ae`` (separate extractors for the L- and M-joint bodies, fitted on time-aligned SA/TA pairs),
  ``cca-aligned`` and ``cca-once`` (beyond the paper: CCA with a basis kept between refits), ``raw`` (each body's
  standardised states);
* aligners pull SA's and TA's features together: ``dann`` (eq. (9)–(11)) and ``mmd``.

The agents are named ``"se"`` (the source expert's demonstrations), ``"sa"`` (the source agent,
L joints) and ``"ta"`` (the paper's target agent, M ≤ L joints). Logits are "expert is one": D = σ(logit).

Adding a method costs one class and one registry line: subclass :class:`FeatureExtractor`,
:class:`Head` or :class:`Aligner`, then add it to ``EXTRACTORS``, ``HEADS`` or ``ALIGNERS``
(docs/adding-a-method.md has a worked example).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Callable, ClassVar, Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .envs import MAX_JOINTS, MIN_JOINTS, StateLayout
from .gwil import gw_rewards
from .ppo import Rollout
from .seeds import IMITATION_STREAMS, streams
from .shaping import Array, StateShaper

if TYPE_CHECKING:
    from .ail import AILConfig

AgentName = Literal["se", "sa", "ta"]
Features = Callable[[torch.Tensor], torch.Tensor]
"""A batch of one agent's (prepared) states to their features."""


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


def procrustes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The orthogonal R minimising ‖a R − b‖ (orthogonal Procrustes: R = U Vᵀ for aᵀb = U S Vᵀ)."""
    u, _, vt = np.linalg.svd(a.T @ b)
    return u @ vt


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


def flat_states(a: np.ndarray) -> np.ndarray:
    """(T, K, D) rollout states as (T·K, D)."""
    return a.reshape(-1, a.shape[-1])


# --- feature extractors ----------------------------------------------------------------------------


class FeatureExtractor(nn.Module):
    """Maps a batch of one agent's states to features z; subclasses set the class attributes.

    The trainer calls :meth:`prepare` once per rollout (raw states to what :meth:`features`
    takes), :meth:`fit` once per iteration on the time-aligned SA/TA rollouts, and the
    discriminator calls :meth:`features`. The discriminator's loss trains
    :meth:`discriminator_parameters` (every parameter unless a subclass says otherwise; the rest
    :meth:`fit` trains).
    """

    name: ClassVar[str]
    """The method-string token."""
    label: ClassVar[str]
    """The tables' name; ``{head}`` stands for the head's label."""
    paper: ClassVar[bool] = True
    """Whether the paper has it (tables label the others 'beyond paper')."""
    shared: ClassVar[bool] = False
    """One network for every agent's features (what attention and the aligners need)."""
    paired: ClassVar[bool] = False
    """:meth:`fit` needs time-aligned SA/TA pairs (several parallel envs)."""
    shapes: ClassVar[bool] = False
    """TA's states are shaped (``insert_slot`` and ``insert_value`` apply)."""
    needs_sa: ClassVar[bool] = False
    """:meth:`fit` reads SA's rollouts (so SA is trained whatever the negatives); implied by ``paired``."""
    second_expert: ClassVar[str | None] = None
    """It reads the demonstrations of a second source expert, given to its constructor as ``second_obs``: of L + 1
    joints ('next') or of the most joints there are ('farthest'); None: none (:meth:`second_joints`)."""
    other_experts: ClassVar[bool] = False
    """Beside the second one, it reads the demonstrations of every other body's expert (neither SE's, TA's nor the
    second expert's), given to its constructor as ``others_obs``, {joints: states} (:meth:`other_joints`)."""
    second_positive: ClassVar[bool] = False
    """The second source expert's states, seen as an L-joint arm at its base (``StateLayout.base_joints``), are the
    discriminator's positives beside SE's (with ``second_expert``)."""
    others_positive: ClassVar[bool] = False
    """Every other body's expert's states, seen in SE's layout (``AILConfig.in_expert_layout``), are the
    discriminator's positives too (with ``other_experts``)."""
    SETTLE_AT: ClassVar[float | None] = None
    """The fraction of the run after which the extractor has chosen: :meth:`fit` gets no SA rollouts and the
    discriminator's negatives are TA's alone, so SA, which only the fit needed by then, takes no more env steps
    (None: never; with ``needs_sa`` and the negatives 'sa+ta')."""
    heads: ClassVar[tuple[str, ...] | None] = None
    """The heads it serves (None: every head)."""
    SETTINGS: ClassVar[tuple[str, ...]] = ()
    """The names of the class constants that change results (part of every run's identity)."""

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__()
        self.config = config
        self.expert_layout, self.agent_layout = StateLayout(config.expert_joints), StateLayout(config.agent_joints)
        self.out_dim = 0

    @classmethod
    def check(cls, config: AILConfig) -> None:
        """Fail before any training where a setting of ``config`` means nothing to this extractor, naming it."""

    @classmethod
    def second_joints(cls, expert_joints: int) -> int | None:
        """The joints of the second source expert it reads beside an ``expert_joints``-joint SE, or None."""
        return {None: None, "next": expert_joints + 1, "farthest": MAX_JOINTS}[cls.second_expert]

    @classmethod
    def other_joints(cls, expert_joints: int, agent_joints: int) -> tuple[int, ...]:
        """The joints of the other bodies' experts it reads (``other_experts``), fewest first; () if none."""
        if not cls.other_experts:
            return ()
        taken = {expert_joints, agent_joints, cls.second_joints(expert_joints)}
        return tuple(j for j in range(MIN_JOINTS, MAX_JOINTS + 1) if j not in taken)

    def layout(self, agent: AgentName) -> StateLayout:
        """The state layout of an agent's body: L joints for SE and SA, M for TA."""
        return self.agent_layout if agent == "ta" else self.expert_layout

    def prepare(self, obs: np.ndarray, agent: AgentName, episode: np.ndarray | None = None) -> torch.Tensor:
        """An agent's raw states as :meth:`features` takes them (``episode``: their episode ids)."""
        return torch.as_tensor(obs)

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        """The features z of a batch of an agent's prepared states."""
        raise NotImplementedError

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        """Fit on one iteration's time-aligned rollouts (SA and TA env k at step t share the reach target);
        returns metrics columns. ``sa`` is None where no term of the method trains SA (never for a
        ``paired`` extractor)."""
        return {}

    def input_names(self) -> list[str]:
        """The names of the dims the extractor reads (the attention vector's dims)."""
        return self.expert_layout.names

    def discriminator_parameters(self) -> list[nn.Parameter]:
        """The parameters the discriminator's loss trains."""
        return list(self.parameters())

    def attention_weights(self) -> np.ndarray | None:
        """softmax(b) of eq. (16)–(17), or None when attention is off."""
        return None


class SharedExtractor(FeatureExtractor):
    """One f_η (two FC layers, ReLU) on standardised inputs, optionally weighted by the attention vector
    (eq. (16)–(17): f_η sees softmax(b) ⊙ s). Subclasses choose the input dims of each agent."""

    shared = True

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__(config, demos_obs)
        dim = len(self.input_names())
        self.norm = Normalizer(dim, self.select(flat_states(demos_obs), "se"))
        self.attention = nn.Parameter(torch.zeros(dim)) if config.attention else None
        self.f_eta = mlp(dim, config.disc.hidden, 0)
        self.out_dim = config.disc.hidden

    def select(self, x: Array, agent: AgentName) -> Array:
        """The dims of an agent's prepared states (numpy or torch) that f_η reads."""
        raise NotImplementedError

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        x = self.norm(self.select(x, agent))
        if self.attention is not None:
            x = torch.softmax(self.attention, 0) * x
        return self.f_eta(x)

    def attention_weights(self) -> np.ndarray | None:
        return None if self.attention is None else torch.softmax(self.attention.detach(), 0).numpy()

    def kept(self) -> torch.Tensor:
        """Which of the selected dims f_η reads (bool): every one."""
        return torch.ones(len(self.input_names()), dtype=torch.bool)


class Shaping(SharedExtractor):
    """State shaping (eq. (8), (14)): TA's states get the L-joint layout, then one f_η serves every agent."""

    name, label, shapes = "shaping", "{head}+StateShaping", True

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__(config, demos_obs)
        self.shaper = StateShaper(config.expert_joints, config.agent_joints, config.insert_slot,
                                  config.insert_value, streams(config.seed, IMITATION_STREAMS)["shaping"])

    def select(self, x: Array, agent: AgentName) -> Array:
        return x  # every dim of the L-joint layout

    def prepare(self, obs: np.ndarray, agent: AgentName, episode: np.ndarray | None = None) -> torch.Tensor:
        return torch.as_tensor(self.shaper(obs, episode) if agent == "ta" else obs).float()

    def get_extra_state(self) -> str:
        return self.shaper.rng_state()

    def set_extra_state(self, state: str) -> None:
        self.shaper.set_rng_state(state)


class Common(SharedExtractor):
    """Beyond the paper: f_η sees only the joint-independent dims (fingertip and target), wherever each
    body's layout puts them; nothing is inserted."""

    name, label, paper = "common", "{head}+common dims", False

    def select(self, x: Array, agent: AgentName) -> Array:
        return x[..., self.layout(agent).common]

    def input_names(self) -> list[str]:
        return list(StateLayout.COMMON)


class FirstJoints(SharedExtractor):
    """Beyond the paper, a diagnostic: f_η sees the first M joints (cos, sin, θ̇) and the target of every body,
    the other description of the expert's reach that an M-joint arm can copy (``separability.VIEWS``). Told the
    layout, as ``common`` is; it asks whether matching SE there makes TA reach."""

    name, label, paper = "first-joints", "{head}+first M joints", False

    def select(self, x: Array, agent: AgentName) -> Array:
        return x[..., self.layout(agent).first_joints(self.config.agent_joints)]

    def input_names(self) -> list[str]:
        return [self.expert_layout.names[i] for i in self.expert_layout.first_joints(self.config.agent_joints)]


class PerDimClassifier(nn.Module):
    """One small classifier per dim (one hidden layer of ``hidden``, ReLU), each reading its own dim only:
    (B, D) inputs to (B, D) logits. Each sees a marginal, so a dim that tells two groups apart is found
    whatever the other dims do."""

    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.w1 = nn.Parameter(torch.empty(dim, hidden).uniform_(-1, 1))
        self.b1 = nn.Parameter(torch.empty(dim, hidden).uniform_(-1, 1))
        bound = hidden ** -0.5
        self.w2 = nn.Parameter(torch.empty(dim, hidden).uniform_(-bound, bound))
        self.b2 = nn.Parameter(torch.empty(dim).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (torch.relu(x[..., None] * self.w1 + self.b1) * self.w2).sum(-1) + self.b2


class Gate(Shaping):
    """Beyond the paper: state shaping with a learned gate on every dim, not told the layout.

    A gate g_d = σ(w_d) per standardised dim x_d. Per dim, a classifier learns SA's from TA's next
    states by that dim alone, seen through the gate as g_d·x_d + (1 − g_d)·ε (ε ~ N(0, 1) drawn afresh
    per sample, so a closed gate carries no information); each gate is trained to defeat its dim's
    classifier (gradient reversal) while paying ``KEEP_PRICE`` for closing. It keeps the dims on which
    the two bodies look alike and closes the ones that tell them apart (the inserted joint, the joints
    the bodies move differently). f_η gets a dim whole where its gate is open (g_d > 0.5) and only
    noise where it is shut (:meth:`mask`). The discriminator's loss trains f_η and the head only;
    ``fit`` reports ``gate[dim]``."""

    name, label, paper, needs_sa = "gate", "{head}+StateShaping+learned gate", False, True
    SETTINGS = ("KEEP_PRICE", "GATE_INIT", "GATE_LR")
    KEEP_PRICE = 0.05
    """The price of closing a dim in the gate's loss, against its classifier's loss (nats)."""
    GATE_INIT = 3.0
    """w at the start: every gate σ(3) ≈ 0.95 open."""
    GATE_LR = 0.01
    """Adam's step size for w and the classifiers: some 600 of the ``disc.steps`` per iteration (half a
    default-budget run) at most to close a gate from GATE_INIT."""
    FIT_ONLY: ClassVar[tuple[str, ...]] = ("gate", "domain")
    """The parameters :meth:`fit` trains (by name prefix); the discriminator's loss trains the rest."""

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__(config, demos_obs)
        dim = len(self.input_names())
        self.gate = nn.Parameter(torch.full((dim,), self.GATE_INIT))
        self.domain = self.body_test(dim, config.disc.hidden)
        self.gate_optimizer = self.fit_optimizer()
        self.noise = torch.Generator().manual_seed(streams(config.seed, IMITATION_STREAMS)["gate"])

    def body_test(self, dim: int, hidden: int) -> nn.Module:
        """The gates' adversary, telling the two groups of :meth:`compared` apart: a classifier per dim."""
        return PerDimClassifier(dim, hidden)

    def compared(self, x_sa: torch.Tensor, x_ta: torch.Tensor,
                 generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """The states the adversary tells apart (class 0, class 1), given a batch of SA's and one of TA's standardised
        next states: SA's and TA's."""
        return x_sa, x_ta

    def body_losses(self, zero: torch.Tensor, one: torch.Tensor) -> torch.Tensor:
        """The adversary's losses on a batch of gated states of each class, one per test (per dim here); the gates
        get their gradient reversed."""
        d_0, d_1 = self.domain(grad_reverse(zero)), self.domain(grad_reverse(one))
        return (F.binary_cross_entropy_with_logits(d_0, torch.zeros_like(d_0), reduction="none")
                + F.binary_cross_entropy_with_logits(d_1, torch.ones_like(d_1), reduction="none")).mean(0)

    def gated(self, x: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """g·x + (1 − g)·ε on standardised states."""
        return g * x + (1 - g) * torch.randn(x.shape, generator=self.noise)

    def mask(self) -> torch.Tensor:
        """What f_η gets of each dim: all of it where the gate is more open than closed, only noise elsewhere."""
        return (self.gate.detach() > 0).float()

    def kept(self) -> torch.Tensor:
        return self.mask().bool()

    def seen(self, x: torch.Tensor) -> torch.Tensor:
        """What f_η gets of a batch of standardised states: each dim through its gate's :meth:`mask`."""
        return self.gated(x, self.mask())

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        x = self.seen(self.norm(x))
        if self.attention is not None:
            x = torch.softmax(self.attention, 0) * x
        return self.f_eta(x)

    def fit_optimizer(self) -> torch.optim.Optimizer:
        """Adam over the ``FIT_ONLY`` parameters."""
        return torch.optim.Adam([p for n, p in self.named_parameters() if n.startswith(self.FIT_ONLY)], lr=self.GATE_LR)

    def discriminator_parameters(self) -> list[nn.Parameter]:
        return [p for n, p in self.named_parameters() if not n.startswith(self.FIT_ONLY)]

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        """``disc.steps`` minibatch steps of the gates' adversary and, reversed, the gates."""
        c = self.config.disc
        x_sa = self.norm(self.prepare(flat_states(sa.next_obs), "sa"))
        x_ta = self.norm(self.prepare(flat_states(ta.next_obs), "ta", ta.episode.reshape(-1)))
        b = min(c.batch_size, x_ta.shape[0])
        for _ in range(c.steps):
            i_sa, i_ta = (torch.randint(x.shape[0], (b,), generator=generator) for x in (x_sa, x_ta))
            g = torch.sigmoid(self.gate)
            tests = self.body_losses(*(self.gated(x, g) for x in self.compared(x_sa[i_sa], x_ta[i_ta], generator)))
            paid, paid_metrics = self.price(g, x_sa[i_sa], generator)
            loss = (self.test_weights() * tests).sum() + paid
            self.gate_optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.gate_optimizer.step()
        return {"gate_domain_loss": tests.mean().item(), **paid_metrics, **self.gate_values()}

    def test_weights(self) -> torch.Tensor | float:
        """How much each of :meth:`body_losses`' tests counts in the gates' loss: all alike."""
        return 1.0

    def gate_values(self) -> dict[str, float]:
        """The ``gate[dim]`` columns: σ(w) per dim."""
        return {f"gate[{n}]": float(v) for n, v in zip(self.input_names(), torch.sigmoid(self.gate.detach()))}

    def price(self, g: torch.Tensor, x_sa: torch.Tensor,
              generator: torch.Generator) -> tuple[torch.Tensor, dict[str, float]]:
        """What the gates g pay besides their classifiers' loss, given a batch of SA's standardised next
        states: ``KEEP_PRICE`` per closed dim."""
        return self.KEEP_PRICE * (1 - g).sum(), {}

    def get_extra_state(self) -> dict:
        return {"shaper": self.shaper.rng_state(), "noise": self.noise.get_state(),
                "optimizer": self.gate_optimizer.state_dict()}

    def set_extra_state(self, state: dict) -> None:
        self.shaper.set_rng_state(state["shaper"])
        self.noise.set_state(state["noise"])
        self.gate_optimizer.load_state_dict(state["optimizer"])


class LeanGate(Gate):
    """Beyond the paper: the learned gate with the opposite price, a test of what the states alone can tell.

    Besides the per-dim SA-vs-TA classifiers, a probe (two FC layers) learns SE's from SA's next states
    through the soft gates; the gates are trained to help it and pay ``OPEN_PRICE`` for each open dim.
    So a dim stays open only where it adds to what tells the expert from a learner of its own body, and
    of dims that carry the same behaviour twice (the joint angles and the fingertip they place) the fewer
    are kept; the per-dim test still shuts what tells the two bodies apart."""

    name, label = "lean-gate", "{head}+StateShaping+lean gate"
    SETTINGS = ("OPEN_PRICE", "GATE_INIT", "GATE_LR")
    OPEN_PRICE = 0.02
    """The price of an open dim in the gates' loss, against the probe's loss (nats)."""
    FIT_ONLY = Gate.FIT_ONLY + ("probe",)

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__(config, demos_obs)
        self.demo_states = self.norm(torch.as_tensor(flat_states(demos_obs)).float())
        self.probe = mlp(len(self.input_names()), config.disc.hidden, 1)
        self.gate_optimizer = self.fit_optimizer()  # again, now with the probe

    def price(self, g: torch.Tensor, x_sa: torch.Tensor,
              generator: torch.Generator) -> tuple[torch.Tensor, dict[str, float]]:
        """The probe's SE-vs-SA loss through the soft gates + ``OPEN_PRICE`` per open dim."""
        i_se = torch.randint(self.demo_states.shape[0], (x_sa.shape[0],), generator=generator)
        p_se = self.probe(self.probed(self.demo_states[i_se], g)).squeeze(-1)
        p_sa = self.probe(self.probed(x_sa, g)).squeeze(-1)
        probe = (F.binary_cross_entropy_with_logits(p_se, torch.ones_like(p_se))
                 + F.binary_cross_entropy_with_logits(p_sa, torch.zeros_like(p_sa)))
        return probe + self.OPEN_PRICE * g.sum(), {"gate_probe_loss": probe.item()}

    def probed(self, x: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """What the probe reads of a batch of standardised states: each dim through its soft gate g."""
        return self.gated(x, g)


class SetGate(LeanGate):
    """Beyond the paper: the lean gate whose SA-vs-TA test reads the gated dims together, not one at a time.

    Dims the two bodies share one at a time can still tell them apart side by side: an M-joint arm's fingertip is
    where its M joint angles put it, an L-joint arm's is not. With one classifier (two FC layers) on every gated dim
    at once, the gates must leave a set of dims whose joint distribution SA and TA share, so of the fingertip and
    the first M joints, which an M-joint arm can match each alone but not both, one is shut; the open price and
    the probe (SE vs SA) choose which: the fewer dims that tell the expert from a learner of its body. (Measured,
    Table VI: what it leaves is TA's joint velocities with the target, and the fingertip only on 3 → 2.)"""

    name, label = "set-gate", "{head}+StateShaping+set gate"

    def body_test(self, dim: int, hidden: int) -> nn.Module:
        """One classifier on the whole gated state."""
        return mlp(dim, hidden, 1)


class MatchGate(SetGate):
    """Beyond the paper: the set gate whose adversary tells TA's states from the expert's, not from SA's.

    The probe keeps open what tells SE from SA (a learner of the expert's body); the adversary, reversed, shuts
    what tells SE from TA. So a set of dims stays open where TA comes as near the expert as a learner of the
    expert's own body does: the description the target body can match, whichever dims carry it. (Measured,
    Table VI: it chooses before TA has learned, and shuts the fingertip.)"""

    name, label = "match-gate", "{head}+StateShaping+match gate"

    def compared(self, x_sa: torch.Tensor, x_ta: torch.Tensor,
                 generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """SE's standardised states (as many as SA's batch) and TA's."""
        return self.demo_states[torch.randint(self.demo_states.shape[0], (x_sa.shape[0],), generator=generator)], x_ta


class ExpertsGate(SetGate):
    """Beyond the paper: the set gate whose adversary tells the expert's states from a second expert's, of another body.

    What two experts of different bodies share is what their task is, not how their bodies do it: an L- and an
    (L + 1)-joint arm that both reach put their fingertips alike and their joints differently. So the adversary,
    reversed, reads SE's demonstrations against those of an (L + 1)-joint expert, seen as an L-joint arm at the
    same base would read them (:meth:`StateLayout.base_joints`: its last joint dropped), and shuts what tells the two
    experts apart; the probe and the open price keep, of the rest, what tells SE from SA. The dims its shaping
    fills in TA's states are shut (it put them there: TA cannot move them). It needs a second expert's
    demonstrations, and is not told which dims are common; SA and TA are not compared."""

    name, label, second_expert = "experts-gate", "{head}+StateShaping+two-expert gate", "next"

    def __init__(self, config: AILConfig, demos_obs: np.ndarray, second_obs: np.ndarray | None = None):
        super().__init__(config, demos_obs)
        self.second_states = (None if second_obs is None  # a finished run's D, loaded without fitting again
                              else self.norm(torch.as_tensor(flat_states(
                                  config.in_expert_layout(second_obs, config.second_expert_joints))).float()))
        self.movable = torch.ones(len(self.input_names()), dtype=torch.bool)
        self.movable[self.shaper.inserted()] = False

    @classmethod
    def check(cls, config: AILConfig) -> None:
        if config.expert_joints + 1 > MAX_JOINTS:
            raise ValueError(f"{cls.name} reads the demonstrations of an expert of more joints than L: "
                             f"expert_joints={config.expert_joints} must be at most {MAX_JOINTS - 1}")
        if config.insert_slot == "random":
            raise ValueError(f"{cls.name} shuts the dims its shaping inserts: insert_slot must name fixed slots, "
                             f"not 'random'")

    def mask(self) -> torch.Tensor:
        """The gate's, with the inserted dims shut."""
        return super().mask() * self.movable

    def compared(self, x_sa: torch.Tensor, x_ta: torch.Tensor,
                 generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """SE's and the second expert's standardised states, as many as SA's batch each."""
        if self.second_states is None:
            raise ValueError("the two-expert gate fits on a second expert's demonstrations: none were given")
        return tuple(x[torch.randint(x.shape[0], (x_sa.shape[0],), generator=generator)]  # type: ignore[return-value]
                     for x in (self.demo_states, self.second_states))


class ExpertsLeanGate(ExpertsGate):
    """Beyond the paper: the two-expert gate whose test of the two experts reads each dim alone, as the lean gate's.

    Two experts of different bodies put their fingertips at the same targets by different paths, so side by side
    the fingertip and the target tell them apart (their joint distribution differs) while each alone barely does
    (the targets are the same, the fingertip ends on them). Testing them together, the two-expert gate shuts one of
    them (against the 6-joint expert the y of both); testing each dim alone keeps them and still shuts the joints,
    whose marginals two bodies' experts do not share. Probe, prices and the shut inserted dims are the two-expert
    gate's."""

    name, label = "experts-lean-gate", "{head}+StateShaping+two-expert lean gate"
    body_test = Gate.body_test


class ExpertsUnionGate(ExpertsLeanGate):
    """Beyond the paper: the two-expert lean gate whose discriminator takes both experts' states as its positives.

    The gate keeps what the two experts share dim by dim, and some of it is still how SE's body moves: two experts of
    neighbouring bodies swing their base joint alike and move their other joints at much the same speeds
    (``separability.experts_share``), so those dims stay open while TA's body reaches with other joint speeds. With
    the (L + 1)-joint expert's states (seen as an L-joint arm at its base) among the positives, the discriminator
    learns an expert of either body from the learners, and what only SE's body does there no longer marks an expert.
    The gate is the two-expert lean gate's."""

    name, label, second_positive = "experts-union-gate", "{head}+StateShaping+two-expert union gate", True

    @classmethod
    def check(cls, config: AILConfig) -> None:
        super().check(config)
        if config.components.head.uses_log_pi and config.negatives == "sa":
            raise ValueError(f"{cls.name} takes the (L + 1)-joint expert's states as positives, whose actions π_SA "
                             f"cannot score: with {config.components.head.name} the negatives must include 'ta'")


class ExpertsSettledGate(ExpertsUnionGate):
    """Beyond the paper: the two-expert union gate whose gates settle half-way, after which TA alone is the negatives.

    SA is among the discriminator's negatives because the gates' probe needs a learner of the expert's body, and
    told the common dims (``common``) that costs TA's reach: with SE against TA alone it reaches further than with SA
    and TA. So the gates choose over the first ``SETTLE_AT`` of the run, as the union gate's do; then they stay as
    they chose, SA leaves (no more env steps) and the discriminator learns SE's and the (L + 1)-joint expert's
    states against TA's alone. Everything else is the union gate's."""

    name, label = "experts-settled-gate", "{head}+StateShaping+two-expert settled gate"
    SETTINGS = ExpertsUnionGate.SETTINGS + ("SETTLE_AT",)
    SETTLE_AT = 0.5

    @classmethod
    def check(cls, config: AILConfig) -> None:
        super().check(config)
        if config.negatives != "sa+ta":
            raise ValueError(f"{cls.name} learns SA and TA as its negatives until it settles, then TA alone: "
                             f"negatives must be 'sa+ta', got {config.negatives!r}")
        if config.components.aligner is not None:
            raise ValueError(f"{cls.name} stops SA half-way, and {config.components.aligner.name} reads SA's "
                             f"features to the end: leave the aligner out")

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        """The union gate's, until the run settles (no SA rollouts): then the gates stay as they are."""
        if sa is not None:
            return super().fit(sa, ta, generator)
        return {"gate_domain_loss": float("nan"), "gate_probe_loss": float("nan"), **self.gate_values()}


class ExpertsAgreementGate(ExpertsSettledGate):
    """Beyond the paper: the two-expert settled gate whose discriminator, and its gates' probe, read each dim only as
    sharply as the two experts agree on it at the same step.

    The gates keep what the two experts share dim by dim, and by that test some joint velocities are nearly as shared
    as the fingertip; step by step they are not (``separability.experts_share``: at the same step of the same
    episode the two experts' fingertips and targets correlate at 0.95–1, their joint velocities at 0.64–0.94). So
    D gets each gated standardised dim x_d as r_d·x_d + √(1 − r_d²)·ε (ε ~ N(0, 1) afresh per sample,
    :meth:`blurred`), r_d the correlation of SE's and the second expert's (L + 1 joints) states in dim d over their
    time-aligned demonstrations (clipped to [0, 1]; 1 where both hold it constant): x̃_d then correlates with x_d as
    the second expert's dim does with SE's. The target and the fingertip come through nearly whole, a joint velocity
    blurred by the bodies' disagreement; nothing is thresholded. The gates' probe (SE vs SA) reads the dims blurred
    alike, so what it keeps open is what tells the expert from a learner as D will read it. Everything else is the
    settled gate's."""

    name, label = "experts-agreement-gate", "{head}+StateShaping+two-expert agreement gate"

    def __init__(self, config: AILConfig, demos_obs: np.ndarray, second_obs: np.ndarray | None = None):
        super().__init__(config, demos_obs, second_obs)
        self.register_buffer("agreement", torch.ones(len(self.input_names())))
        if second_obs is not None:  # else a finished run's D, whose agreement its state holds
            second = flat_states(config.in_expert_layout(second_obs, config.second_expert_joints))
            self.agreement[:] = self.experts_agreement(flat_states(demos_obs), second)

    @staticmethod
    def experts_agreement(a: np.ndarray, b: np.ndarray) -> torch.Tensor:
        """r_d per dim of two time-aligned (N, D) batches of states: their correlation (in float64) clipped to
        [0, 1]; 1 where both are constant (they agree), 0 where only one is (it says nothing of the other)."""
        if a.shape != b.shape:
            raise ValueError(f"the agreement of two experts needs time-aligned demonstrations of the same episodes "
                             f"and lengths: got {a.shape[0]} and {b.shape[0]} states")
        a, b = (x.astype(np.float64) - x.mean(0, dtype=np.float64) for x in (a, b))
        constant_a, constant_b = a.std(0) < 1e-6, b.std(0) < 1e-6
        either = constant_a | constant_b
        r = (a * b).sum(0) / np.where(either, 1.0, np.sqrt((a * a).sum(0) * (b * b).sum(0)))
        r = np.where(constant_a & constant_b, 1.0, np.where(either, 0.0, r.clip(0, 1)))
        return torch.as_tensor(r, dtype=torch.float32)

    def blurred(self, x: torch.Tensor) -> torch.Tensor:
        """r_d·x_d + √(1 − r_d²)·ε per dim of a batch of gated standardised states."""
        r = self.agreement
        return r * x + torch.sqrt(1 - r ** 2) * torch.randn(x.shape, generator=self.noise)

    def seen(self, x: torch.Tensor) -> torch.Tensor:
        return self.blurred(super().seen(x))

    def probed(self, x: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return self.blurred(super().probed(x, g))


class ExpertsFarthestGate(ExpertsAgreementGate):
    """Beyond the paper: the two-expert agreement gate whose second expert is the one of the most joints there are.

    An expert of a neighbouring body moves its joints much as SE does, so their agreement blurs the joint velocities
    little: a 4- and a 5-joint expert's θ̇ correlate at 0.83–0.94 at the same step, a 4- and a 6-joint expert's at
    0.56–0.69, while the fingertip still agrees at 0.95–1 (``separability.experts_share``). Reading the
    demonstrations of the ``MAX_JOINTS``-joint expert (seen as an L-joint arm at its base) for the gates' test, the
    positives and the agreement alike, D reads the velocities as blurred as the bodies furthest apart disagree on
    them. With L = ``MAX_JOINTS`` − 1 it is the agreement gate. Everything else is the agreement gate's."""

    name, label = "experts-farthest-gate", "{head}+StateShaping+farthest-expert agreement gate"
    second_expert = "farthest"


class ExpertsAllGate(ExpertsFarthestGate):
    """Beyond the paper: the farthest-expert agreement gate whose agreement r_d is the least of every other body's.

    One expert of another body agrees with SE in a dim by how that pair of bodies move, and another pair may disagree
    where it agreed: against the 6-joint expert a 4-joint SE's θ̇2 agrees at 0.59, against a 2-joint one not at all
    (its arm has no joint there). So r_d is the least agreement with SE over the experts of every body there is but
    SE's and TA's (:meth:`other_joints` and the second expert): D and the gates' probe read a dim only as sharply as
    every other body's expert agrees on it. An expert of fewer joints than L is seen as an L-joint arm the way TA is,
    by the run's shaping (the joints it lacks inserted, so r = 0 there); one of more, at its base. The gates' test
    and the positives read the second expert (the farthest one), as the farthest-expert gate's do."""

    name, label, other_experts = "experts-all-gate", "{head}+StateShaping+all-experts agreement gate", True

    @classmethod
    def check(cls, config: AILConfig) -> None:
        super().check(config)
        if not isinstance(config.insert_slot, (int, np.integer)):
            raise ValueError(f"{cls.name} shapes every other body's expert of fewer joints as it shapes TA: "
                             f"insert_slot must be one joint number, got {config.insert_slot!r}")
        fewest = min(cls.other_joints(config.expert_joints, config.agent_joints) + (config.expert_joints,))
        if config.insert_slot > fewest + 1:
            raise ValueError(f"{cls.name} shapes the {fewest}-joint expert as it shapes TA: insert_slot="
                             f"{config.insert_slot} leaves no room for its {config.expert_joints - fewest} missing "
                             f"joints (at most {fewest + 1})")

    def __init__(self, config: AILConfig, demos_obs: np.ndarray, second_obs: np.ndarray | None = None,
                 others_obs: dict[int, np.ndarray] | None = None):
        super().__init__(config, demos_obs, second_obs)
        se = flat_states(demos_obs)
        for joints, obs in (others_obs or {}).items():  # none: a finished run's D, whose agreement its state holds
            seen = flat_states(config.in_expert_layout(obs, joints))
            self.agreement[:] = torch.minimum(self.agreement, self.experts_agreement(se, seen))


class ExpertsAllUnionGate(ExpertsAllGate):
    """Beyond the paper: the all-experts agreement gate whose discriminator takes every other body's expert as its
    positives.

    The union gate's reason, for every body: with the second expert's states among the positives, what only SE's body
    does no longer marks an expert, but what SE's and the 6-joint body do alike still can. With the states of the
    experts of every body but TA's among them (each in SE's layout as the gate reads it: one of fewer joints shaped as
    TA is, one of more at its base), an expert is what all of them are: a joint velocity TA's arm would have to
    copy from SE's body is no mark of one. Gates, probe, agreement and settling are the all-experts gate's."""

    name, label, others_positive = "experts-all-union-gate", "{head}+StateShaping+all-experts union gate", True


class ExpertsBoundedGate(ExpertsAllUnionGate):
    """Beyond the paper: the all-experts union gate whose discriminator, and its gates' probe, read each dim within
    the range SE's demonstrations span.

    The blur r_d·x_d + √(1 − r_d²)·ε hides what r_d says only of values on SE's scale: a 5-joint expert holds its
    last joint nearly straight, and the other bodies' experts, bending theirs further there, lie up to some 200 of
    SE's standard deviations out in cos θ5 (on 5 → 4 the least agreement r is 0.10 there), where even a tenth of
    such a value stands out of the noise. D then reads how straight TA holds its last joint, and the probe (SE vs
    SA) keeps such dims open and the fingertip's y, which they make redundant, shut. So each standardised dim is
    clamped to SE's demonstrations' least and greatest value before the blur (:meth:`blurred`); within that range
    nothing changes. Everything else is the all-experts union gate's."""

    name, label = "experts-bounded-gate", "{head}+StateShaping+bounded all-experts union gate"

    def __init__(self, config: AILConfig, demos_obs: np.ndarray, second_obs: np.ndarray | None = None,
                 others_obs: dict[int, np.ndarray] | None = None):
        super().__init__(config, demos_obs, second_obs, others_obs)
        self.register_buffer("low", self.demo_states.min(0).values)
        self.register_buffer("high", self.demo_states.max(0).values)

    def blurred(self, x: torch.Tensor) -> torch.Tensor:
        """The agreement gate's blur of each dim clamped to [``low``, ``high``], SE's range."""
        return super().blurred(torch.clamp(x, self.low, self.high))


class ExpertsStepwiseGate(ExpertsBoundedGate):
    """Beyond the paper: the bounded gate whose test of the experts counts each dim only as much as they disagree on
    it at the same step.

    The gates' adversary tells SE's states from the farthest expert's one dim at a time, by its marginal alone, and by
    that test two dims can look alike that step by step are not: on 4 → 2 it tells the 4- from the 6-joint expert by
    the fingertip's y about as well as by θ̇4 (``separability.experts_share``: 0.57 and 0.60), though at the same step
    y_f agrees at r 0.95 and θ̇4 at 0.59 (the least over the other bodies' experts). Where two experts reach
    alike, their fingertips differ in where along the path they are, not in where they go. So each dim's test is
    weighed by 1 − r_d in the gates' loss (:meth:`test_weights`): a dim every other body's expert follows step by step
    is barely pushed shut, one they do not follow, as hard as before. Everything else is the bounded gate's."""

    name, label = "experts-stepwise-gate", "{head}+StateShaping+stepwise bounded all-experts gate"

    def test_weights(self) -> torch.Tensor:
        """1 − r_d per dim, r the agreement D's blur reads."""
        return 1 - self.agreement


class CCA(FeatureExtractor):
    """Separate linear extractors for the two bodies: the canonical directions of SA's and TA's
    time-aligned next states (ridge ``disc.cca_reg``), refitted every iteration as the paper's
    baselines are. CCA defines its directions only up to sign and rotation, so consecutive fits can
    hand the head a different feature space: ``cca_turn`` logs the mean cosine between each
    direction and its previous fit."""

    name, label, paired = "cca", "{head}+CCA", True

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__(config, demos_obs)
        L, M = self.expert_layout, self.agent_layout
        self.norm_sa, self.norm_ta = Normalizer(L.dim, flat_states(demos_obs)), Normalizer(M.dim)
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
        w_sa, w_ta, corr = cca(xs, xt, self.out_dim, self.config.disc.cca_reg)
        if not first:
            w_sa, w_ta = self.next_basis(xs, w_sa, w_ta)
        old = self.w_sa.numpy().astype(np.float64)
        norms = np.linalg.norm(old, axis=0) * np.linalg.norm(w_sa, axis=0)
        turn = float(np.mean(np.sum(old * w_sa, axis=0) / norms)) if not first else float("nan")
        self.w_sa.copy_(torch.as_tensor(w_sa, dtype=torch.float32))
        self.w_ta.copy_(torch.as_tensor(w_ta, dtype=torch.float32))
        return {"cca_corr": float(corr.mean()), "cca_turn": turn}


class AlignedCCA(CCA):
    """Beyond the paper: CCA refitted every iteration, each new basis rotated onto the previous one
    (orthogonal Procrustes on this iteration's SA features), so the head keeps its feature space."""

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

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__(config, demos_obs)
        L, M, h = self.expert_layout, self.agent_layout, config.disc.hidden
        self.norm_sa, self.norm_ta = Normalizer(L.dim, flat_states(demos_obs)), Normalizer(M.dim)
        self.enc_sa, self.dec_sa = mlp(L.dim, h, h), mlp(h, h, L.dim)
        self.enc_ta, self.dec_ta = mlp(M.dim, h, h), mlp(h, h, M.dim)
        self.out_dim = h
        self.optimizer = torch.optim.Adam(self.parameters(), lr=config.disc.learning_rate)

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
        c = self.config.disc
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
    """Each body's own standardised states, for a head that compares within each domain only (GWIL): SE's
    and SA's by the demonstrations' statistics, TA's by its first rollout's."""

    name, label, paper, heads = "raw", "{head}", False, ("gwil",)

    def __init__(self, config: AILConfig, demos_obs: np.ndarray):
        super().__init__(config, demos_obs)
        self.norm_sa = Normalizer(self.expert_layout.dim, flat_states(demos_obs))
        self.norm_ta = Normalizer(self.agent_layout.dim)

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        return self.norm_ta(x) if agent == "ta" else self.norm_sa(x)

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        if not self.norm_ta.fitted:
            self.norm_ta.fit(ta.obs)
        return {}


# --- heads -------------------------------------------------------------------------------------------


class Head(nn.Module):
    """The imitation algorithm on features: D's logits, and TA's reward."""

    name: ClassVar[str]
    label: ClassVar[str]
    paper: ClassVar[bool] = True
    uses_log_pi: ClassVar[bool] = False
    """Whether the logits need log π(a|s) of the policy that produced the samples."""
    adversarial: ClassVar[bool] = True
    """Trained as a discriminator (SE against the negatives); if not, :meth:`episode_rewards` rewards TA."""
    extractors: ClassVar[tuple[str, ...] | None] = None
    """The extractors it works on (None: every extractor)."""

    def __init__(self, feat_dim: int, config: AILConfig):
        super().__init__()
        self.config = config

    def logits(self, features: Features, x: torch.Tensor, x_next: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def ta_reward(self, features: Features, x: torch.Tensor, x_next: torch.Tensor) -> torch.Tensor:
        """TA's reward (paper section V): −log(1 − D) = softplus(logit) unless the head says otherwise."""
        return F.softplus(self.logits(features, x, x_next, torch.zeros(x.shape[0])))


class Gail(Head):
    """Eq. (1), state-only: logit = g(z_{t+1}), the features of the state the action reached."""

    name, label = "gail", "GAIL"

    def __init__(self, feat_dim: int, config: AILConfig):
        super().__init__(feat_dim, config)
        self.g = mlp(feat_dim, config.disc.hidden, 1)

    def logits(self, features: Features, x: torch.Tensor, x_next: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
        return self.g(features(x_next)).squeeze(-1)


class Airl(Head):
    """Eq. (3)–(4): logit = r_φ(z_t) + γ V_ψ(z_{t+1}) − V_ψ(z_t) − log π(a|s); TA is rewarded with r_φ(z_{t+1})."""

    name, label, uses_log_pi = "airl", "AIRL", True

    def __init__(self, feat_dim: int, config: AILConfig):
        super().__init__(feat_dim, config)
        self.r_phi, self.v_psi = mlp(feat_dim, config.disc.hidden, 1), mlp(feat_dim, config.disc.hidden, 1)

    def logits(self, features: Features, x: torch.Tensor, x_next: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
        z_next = features(x_next)
        z = features(x)
        return airl_logit(self.r_phi(z).squeeze(-1), self.v_psi(z).squeeze(-1), self.v_psi(z_next).squeeze(-1),
                          log_pi, self.config.ppo.gamma)

    def ta_reward(self, features: Features, x: torch.Tensor, x_next: torch.Tensor) -> torch.Tensor:
        return self.r_phi(features(x_next)).squeeze(-1)


class Gwil(Head):
    """GWIL (Fickinger et al., 2022), the prior art: not adversarial. Each TA episode is rewarded by its
    Gromov-Wasserstein coupling with an expert episode (``gwil.gw_rewards``), each in its own body's
    standardised states; TA episode k of iteration i is paired with demonstration (i·K + k) mod E, so
    every demonstration is used and none is chosen by its reach target."""

    name, label, paper, adversarial, extractors = "gwil", "GWIL [Fickinger+]", False, False, ("raw",)

    def episode_rewards(self, ta: np.ndarray, se: np.ndarray, first: int) -> np.ndarray:
        """(K, T) rewards of TA's K episodes (K, T, D_M) against the expert episodes (E, T, D_L)."""
        return np.stack([gw_rewards(episode, se[(first + k) % len(se)]) for k, episode in enumerate(ta)])


# --- aligners ------------------------------------------------------------------------------------------


class Aligner(nn.Module):
    """A term added to the discriminator's loss that pulls SA's and TA's features together."""

    name: ClassVar[str]
    label: ClassVar[str]
    paper: ClassVar[bool] = True
    stats: ClassVar[tuple[str, ...]]
    """The metrics columns :meth:`loss` reports."""

    def __init__(self, feat_dim: int, config: AILConfig):
        super().__init__()
        self.config = config

    def loss(self, z_sa: torch.Tensor, z_ta: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        raise NotImplementedError


class Dann(Aligner):
    """Eq. (9)–(11): a domain classifier (SA is domain 0, TA domain 1) behind the gradient reversal layer."""

    name, label, stats = "dann", "DANN", ("domain_loss",)

    def __init__(self, feat_dim: int, config: AILConfig):
        super().__init__(feat_dim, config)
        self.domain = mlp(feat_dim, config.disc.hidden, 1)

    def loss(self, z_sa: torch.Tensor, z_ta: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        w = self.config.disc.dann_weight
        d_sa = self.domain(grad_reverse(z_sa, w)).squeeze(-1)
        d_ta = self.domain(grad_reverse(z_ta, w)).squeeze(-1)
        domain = (F.binary_cross_entropy_with_logits(d_sa, torch.zeros_like(d_sa))
                  + F.binary_cross_entropy_with_logits(d_ta, torch.ones_like(d_ta)))
        return domain, {"domain_loss": domain.item()}


class Mmd(Aligner):
    """MMD² (Gaussian kernel of width ``disc.mmd_width``) between SA's and TA's features, weighted."""

    name, label, stats = "mmd", "MMD", ("mmd",)

    def loss(self, z_sa: torch.Tensor, z_ta: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        m = mmd2(z_sa, z_ta, self.config.disc.mmd_width)
        return self.config.disc.mmd_weight * m, {"mmd": m.item()}


# --- the registry --------------------------------------------------------------------------------------

HEADS: dict[str, type[Head]] = {"gail": Gail, "airl": Airl, "gwil": Gwil}
EXTRACTORS: dict[str, type[FeatureExtractor]] = {"shaping": Shaping, "cca": CCA, "ae": Autoencoders,
                                                  "common": Common, "gate": Gate, "lean-gate": LeanGate,
                                                  "set-gate": SetGate, "match-gate": MatchGate,
                                                  "experts-gate": ExpertsGate, "experts-lean-gate": ExpertsLeanGate,
                                                  "experts-union-gate": ExpertsUnionGate,
                                                  "experts-settled-gate": ExpertsSettledGate,
                                                  "experts-agreement-gate": ExpertsAgreementGate,
                                                  "experts-farthest-gate": ExpertsFarthestGate,
                                                  "experts-all-gate": ExpertsAllGate,
                                                  "experts-all-union-gate": ExpertsAllUnionGate,
                                                  "experts-bounded-gate": ExpertsBoundedGate,
                                                  "experts-stepwise-gate": ExpertsStepwiseGate,
                                                  "first-joints": FirstJoints,
                                                  "cca-aligned": AlignedCCA, "cca-once": FrozenCCA, "raw": Raw}
ALIGNERS: dict[str, type[Aligner]] = {"dann": Dann, "mmd": Mmd}


@dataclasses.dataclass(frozen=True)
class Method:
    """The components a method string names."""

    head: type[Head]
    extractor: type[FeatureExtractor]
    aligner: type[Aligner] | None = None

    @property
    def name(self) -> str:
        return "+".join(c.name for c in (self.head, self.extractor, self.aligner) if c is not None)

    @property
    def paper(self) -> bool:
        return all(c.paper for c in (self.head, self.extractor, self.aligner) if c is not None)

    def display(self, beyond_paper: bool = False) -> str:
        """The tables' name, e.g. 'AIRL+StateShaping+DANN', 'GAIL+common dims (beyond paper)'; ``beyond_paper``
        labels a paper method run with a setting the paper does not have."""
        text = self.extractor.label.format(head=self.head.label)
        if self.aligner is not None:
            text += f"+{self.aligner.label}"
        return text if self.paper and not beyond_paper else f"{text} (beyond paper)"

    @property
    def label(self) -> str:
        return self.display()

    def settings(self) -> dict[str, float]:
        """The components' constants that change results, e.g. {'gate.KEEP_PRICE': 0.05} (empty for most)."""
        return {f"{c.name}.{n}": getattr(c, n) for c in (self.head, self.extractor, self.aligner)
                if c is not None for n in getattr(c, "SETTINGS", ())}


def _fits(head: type[Head], extractor: type[FeatureExtractor]) -> bool:
    return ((head.extractors is None or extractor.name in head.extractors)
            and (extractor.heads is None or head.name in extractor.heads))


def method_names() -> list[str]:
    """Every method the registry can build (aligners go with adversarial heads on shared extractors only)."""
    pairs = [(h, e) for h, hc in HEADS.items() for e, ec in EXTRACTORS.items() if _fits(hc, ec)]
    return [f"{h}+{e}" for h, e in pairs] + [f"{h}+{e}+{a}" for h, e in pairs
                                             if HEADS[h].adversarial and EXTRACTORS[e].shared for a in ALIGNERS]


def parse_method(text: str) -> Method:
    """'airl+shaping+dann' → Method(Airl, Shaping, Dann); a bad string gets the list of known methods."""
    if isinstance(text, str) and text in method_names():
        parts = text.split("+")
        return Method(HEADS[parts[0]], EXTRACTORS[parts[1]], ALIGNERS[parts[2]] if len(parts) == 3 else None)
    raise ValueError(f"unknown method {text!r}; known methods: {', '.join(method_names())}")


def adversarial(text: str) -> bool:
    """Whether a method string's head trains a discriminator (True where the registry no longer knows it)."""
    try:
        return parse_method(text).head.adversarial
    except ValueError:
        return True


def method_label(text: str, beyond_paper: bool = False) -> str:
    """The tables' name of a method string (the string itself if the registry no longer knows it)."""
    try:
        return parse_method(text).display(beyond_paper)
    except ValueError:
        return text
