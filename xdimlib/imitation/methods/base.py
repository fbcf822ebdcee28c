"""The interfaces of a method's components (paper Fig. 3) and what they are given.

A component is built from a :class:`Context` (the bodies, the shaping and discriminator settings, the run's seed:
nothing of the trainer) and, for a feature extractor, ``sources``: each body's expert's demonstration states by
its number of joints (SE's always; other bodies' where the extractor reads them, :meth:`FeatureExtractor.source_joints`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import ClassVar, Literal

import numpy as np
import torch
from torch import nn

from ...learn.ppo import Rollout
from ...sim.families import get_family
from ...sim.shaping import Layout, LayoutOf, SlotSpec, ValueSpec, in_layout

AgentName = Literal["se", "sa", "ta"]
"""The source expert's demonstrations, the source agent (L joints) and the paper's target agent (M ≤ L joints)."""
Features = Callable[[torch.Tensor], torch.Tensor]
"""A batch of one agent's (prepared) states to their features."""
REACHER_SIZES = get_family("reacher").sizes
"""The reachers' bodies, 2 to 6 joints: the bodies an extractor that reads other experts picks from by default."""
Sources = Mapping[int, np.ndarray]
"""Each body's expert's demonstration states (..., 3J + 6) by its joints J."""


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
    """SE samples and samples of each negative agent per discriminator step."""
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
class Context:
    """What a run tells its method's components: the two bodies (their sizes in the task family ``family``), how TA's
    states are shaped, the discriminator's settings, the discount and the run's seed (``seeds.IMITATION_STREAMS``)."""

    expert_joints: int
    agent_joints: int
    insert_slot: SlotSpec
    insert_value: ValueSpec
    attention: bool
    seed: int
    gamma: float
    disc: DiscConfig
    family: str = "reacher"

    @property
    def sizes(self) -> range:
        """Every body's size in the family."""
        return get_family(self.family).sizes

    @property
    def layout_of(self) -> LayoutOf:
        """The family's layout class (a body's size → its ``shaping.Layout``)."""
        return get_family(self.family).layout_class()

    @property
    def expert_layout(self) -> Layout:
        return self.layout_of(self.expert_joints)

    @property
    def agent_layout(self) -> Layout:
        return self.layout_of(self.agent_joints)

    def in_expert_layout(self, obs: np.ndarray, joints: int) -> np.ndarray:
        """A ``joints``-joint expert's states in SE's L-joint layout (``shaping.in_layout``): at its base where it has
        more joints, shaped by the run's ``insert_slot`` and ``insert_value`` where it has fewer."""
        return in_layout(obs, joints, self.expert_joints, self.insert_slot, self.insert_value, self.layout_of)


class Component(nn.Module):
    """What every head, extractor and aligner declares for the registry and the tables."""

    name: ClassVar[str]
    """The method-string token."""
    label: ClassVar[str]
    """The tables' name (an extractor's holds ``{head}`` for the head's label)."""
    paper: ClassVar[bool] = True
    """Whether the paper has it (tables label the others 'beyond paper')."""
    setting: ClassVar[str] = "paper"
    """What it is given beyond the paper's setting (a key of ``methods.SETTING_TEXT``): 'paper', 'told' (which
    dims the bodies share) or 'several experts' (demonstrations of other bodies' experts as well)."""
    SETTINGS: ClassVar[tuple[str, ...]] = ()
    """The names of the class constants that change results (part of every run's identity)."""

    @classmethod
    def settings(cls) -> dict[str, float]:
        """The constants that change results, by name (empty for most)."""
        return {n: getattr(cls, n) for n in cls.SETTINGS}


class FeatureExtractor(Component):
    """Maps a batch of one agent's states to features z.

    The trainer calls :meth:`prepare` once per rollout (raw states to what :meth:`features` takes), :meth:`fit` once
    per iteration on the time-aligned SA/TA rollouts, and the discriminator calls :meth:`features`. The
    discriminator's loss trains :meth:`discriminator_parameters` (every parameter unless a subclass says otherwise;
    the rest :meth:`fit` trains).
    """

    shared: ClassVar[bool] = False
    """One network for every agent's features (what attention and the aligners need)."""
    paired: ClassVar[bool] = False
    """:meth:`fit` needs time-aligned SA/TA pairs (several parallel envs)."""
    shapes: ClassVar[bool] = False
    """TA's states are shaped (``insert_slot`` and ``insert_value`` apply)."""
    needs_sa: ClassVar[bool] = False
    """:meth:`fit` reads SA's rollouts (so SA is trained whatever the negatives); implied by ``paired``."""
    heads: ClassVar[tuple[str, ...] | None] = None
    """The heads it serves (None: every head)."""
    settle_at: ClassVar[float | None] = None
    """The fraction of the run after which :meth:`fit` gets no SA rollouts and the discriminator's negatives are TA's
    alone, so SA takes no more env steps (None: never)."""

    def __init__(self, context: Context, sources: Sources):
        super().__init__()
        self.context = context
        self.expert_layout, self.agent_layout = context.expert_layout, context.agent_layout
        self.out_dim = 0

    @classmethod
    def check(cls, context: Context, negatives: str, head: type[Head], aligner: type[Aligner] | None) -> None:
        """Fail before any training where a setting means nothing to this extractor, naming it."""

    @classmethod
    def second_joints(cls, expert_joints: int, sizes: range = REACHER_SIZES) -> int | None:
        """The size of the second source expert it reads beside SE of size ``expert_joints``, or None; ``sizes``:
        the task family's bodies (``TaskFamily.sizes``)."""
        return None

    @classmethod
    def other_joints(cls, expert_joints: int, agent_joints: int, sizes: range = REACHER_SIZES) -> tuple[int, ...]:
        """The sizes of the other bodies' experts it reads beside SE and the second expert, smallest first."""
        return ()

    @classmethod
    def source_joints(cls, expert_joints: int, agent_joints: int, sizes: range = REACHER_SIZES) -> tuple[int, ...]:
        """Every body whose expert's demonstrations it reads: SE's, the second expert's, the others'."""
        second = cls.second_joints(expert_joints, sizes)
        return (expert_joints, *([second] if second else []), *cls.other_joints(expert_joints, agent_joints, sizes))

    @classmethod
    def positive_joints(cls, expert_joints: int, agent_joints: int, sizes: range = REACHER_SIZES) -> tuple[int, ...]:
        """The other bodies whose experts' transitions join SE's as the discriminator's positives (none here)."""
        return ()

    def layout(self, agent: AgentName) -> Layout:
        """The state layout of an agent's body: L joints for SE and SA, M for TA."""
        return self.agent_layout if agent == "ta" else self.expert_layout

    def prepare(self, obs: np.ndarray, agent: AgentName, episode: np.ndarray | None = None) -> torch.Tensor:
        """An agent's raw states as :meth:`features` takes them (``episode``: their episode ids)."""
        return torch.as_tensor(obs)

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        """The features z of a batch of an agent's prepared states."""
        raise NotImplementedError

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        """Fit on one iteration's time-aligned rollouts (SA and TA env k at step t share the reach target); returns
        metrics columns. ``sa`` is None where no term of the method trains SA (never for a ``paired`` extractor)."""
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


class Head(Component):
    """The imitation algorithm on features: D's logits, and TA's reward."""

    uses_log_pi: ClassVar[bool] = False
    """Whether the logits need log π(a|s) of the policy that produced the samples."""
    adversarial: ClassVar[bool] = True
    """Trained as a discriminator (SE against the negatives); if not, ``episode_rewards`` rewards TA."""
    extractors: ClassVar[tuple[str, ...] | None] = None
    """The extractors it works on (None: every extractor)."""

    def __init__(self, feat_dim: int, context: Context):
        super().__init__()
        self.context = context

    def logits(self, features: Features, x: torch.Tensor, x_next: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def ta_reward(self, features: Features, x: torch.Tensor, x_next: torch.Tensor) -> torch.Tensor:
        """TA's reward (paper section V): −log(1 − D) = softplus(logit) unless the head says otherwise."""
        return nn.functional.softplus(self.logits(features, x, x_next, torch.zeros(x.shape[0])))


class Aligner(Component):
    """A term added to the discriminator's loss that pulls SA's and TA's features together."""

    stats: ClassVar[tuple[str, ...]]
    """The metrics columns :meth:`loss` reports."""

    def __init__(self, feat_dim: int, context: Context):
        super().__init__()
        self.context = context

    def loss(self, z_sa: torch.Tensor, z_ta: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        raise NotImplementedError


# --- pieces the components share ------------------------------------------------------------------------


def mlp(inp: int, hidden: int, out: int) -> nn.Sequential:
    """Two FC layers of ``hidden`` with ReLU (paper), then a linear output (none if out == 0)."""
    layers: list[nn.Module] = [nn.Linear(inp, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()]
    return nn.Sequential(*layers, nn.Linear(hidden, out)) if out else nn.Sequential(*layers)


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
    """(..., D) states as (N, D)."""
    return a.reshape(-1, a.shape[-1])
