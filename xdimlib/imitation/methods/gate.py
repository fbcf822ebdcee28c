"""Beyond the paper: the gate, state shaping with a learned gate on every dim, configured by a :class:`GateSpec`.

A gate g_d = σ(w_d) per standardised dim x_d. An adversary learns to tell two groups of next states apart by what
the gates let through, g_d·x_d + (1 − g_d)·ε (ε ~ N(0, 1) drawn afresh per sample, so a closed gate carries no
information); the gates are trained to defeat it (gradient reversal) while paying a price. f_η then gets a dim whole
where its gate is open (g_d > 0.5) and only noise where it is shut. The discriminator's loss trains f_η and the head
only; :meth:`Gate.fit` trains the gates and their adversary, and reports ``gate[dim]``.

Two presets are registered: :class:`LearnedGate` (``gate``: SA against TA, the paper's setting, not told the layout)
and :class:`StepwiseGate` (``experts-stepwise-gate``: SE against experts of other bodies, the setting of several
experts). The designs tried on the way are described, with the commit that holds their code, in docs/lab-notes.md.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ...core.seeds import IMITATION_STREAMS, streams
from ...learn.ppo import Rollout
from .base import REACHER_SIZES, AgentName, Aligner, Context, Head, Sources, flat_states, grad_reverse, mlp
from .extractors import Shaping


@dataclasses.dataclass(frozen=True)
class GateSpec:
    """What a gate compares, how it tests and what it pays, which other experts it reads and how D reads the dims."""

    compared: Literal["sa-ta", "se-expert"] = "sa-ta"
    """The adversary's two groups: SA's and TA's next states, or SE's demonstrations and the second expert's (seen as
    an L-joint arm at its base). In 'se-expert' the adversary never sees TA, so the dims shaping fills are kept shut."""
    test: Literal["per-dim", "joint"] = "per-dim"
    """One small classifier per dim, each reading its own dim (a marginal), or one classifier on every gated dim."""
    price: Literal["keep", "probe"] = "keep"
    """``keep_price`` per closed dim; or a probe (two FC layers) learning SE's from SA's states through the soft
    gates, which the gates help, plus ``open_price`` per open dim."""
    second_expert: Literal["next", "farthest"] | None = None
    """A second source expert: of L + 1 joints, or of the most joints there are (None: none)."""
    other_experts: bool = False
    """Every other body's expert too (neither SE's, TA's nor the second's): one of fewer joints seen as TA is shaped,
    one of more at its base."""
    positives: Literal["se", "experts"] = "se"
    """D's positives: SE's transitions, or those of every expert the gate reads, in SE's layout."""
    blur: bool = False
    """D and the probe read each gated dim as r_d·x_d + √(1 − r_d²)·ε, r_d the least correlation of SE's with each
    other expert's states in dim d at the same step of the same demonstration episode."""
    bound: bool = False
    """Each dim clamped to the range of SE's demonstrations before the blur."""
    weighting: Literal["equal", "disagreement"] = "equal"
    """Each dim's test counts alike in the gates' loss, or by 1 − r_d."""
    settle_at: float | None = None
    """The fraction of the run after which the gates stay as they are, SA stops and TA alone is D's negatives."""
    keep_price: float = 0.05
    """The price of a closed dim against the adversary's loss (nats), with ``price='keep'``."""
    open_price: float = 0.02
    """The price of an open dim against the probe's loss (nats), with ``price='probe'``."""
    init: float = 3.0
    """w at the start: every gate σ(3) ≈ 0.95 open."""
    lr: float = 0.01
    """Adam's step size for w, the adversary and the probe."""

    def __post_init__(self) -> None:
        needs_second = [f for f, on in (("compared='se-expert'", self.compared == "se-expert"),
                                         ("other_experts", self.other_experts), ("positives='experts'",
                                         self.positives == "experts"), ("blur", self.blur)) if on]
        if needs_second and self.second_expert is None:
            raise ValueError(f"GateSpec: {needs_second[0]} reads other experts: name a second_expert")
        if (self.bound or self.weighting == "disagreement") and not self.blur:
            raise ValueError("GateSpec: bound and weighting='disagreement' read the experts' agreement: set blur")
        if self.settle_at is not None and not 0 < self.settle_at < 1:
            raise ValueError(f"GateSpec: settle_at must lie in (0, 1), got {self.settle_at}")


class PerDimClassifier(nn.Module):
    """One small classifier per dim (one hidden layer of ``hidden``, ReLU), each reading its own dim only: (B, D)
    inputs to (B, D) logits. Each sees a marginal, so a dim that tells two groups apart is found whatever the other
    dims do."""

    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.w1 = nn.Parameter(torch.empty(dim, hidden).uniform_(-1, 1))
        self.b1 = nn.Parameter(torch.empty(dim, hidden).uniform_(-1, 1))
        bound = hidden ** -0.5
        self.w2 = nn.Parameter(torch.empty(dim, hidden).uniform_(-bound, bound))
        self.b2 = nn.Parameter(torch.empty(dim).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (torch.relu(x[..., None] * self.w1 + self.b1) * self.w2).sum(-1) + self.b2


def experts_agreement(a: np.ndarray, b: np.ndarray) -> torch.Tensor:
    """r_d per dim of two time-aligned (N, D) batches of states: their correlation (in float64) clipped to [0, 1]; 1
    where both are constant (they agree), 0 where only one is (it says nothing of the other)."""
    if a.shape != b.shape:
        raise ValueError(f"the agreement of two experts needs time-aligned demonstrations of the same episodes and "
                         f"lengths: got {a.shape[0]} and {b.shape[0]} states")
    a, b = (x.astype(np.float64) - x.mean(0, dtype=np.float64) for x in (a, b))
    constant_a, constant_b = a.std(0) < 1e-6, b.std(0) < 1e-6
    either = constant_a | constant_b
    r = (a * b).sum(0) / np.where(either, 1.0, np.sqrt((a * a).sum(0) * (b * b).sum(0)))
    r = np.where(constant_a & constant_b, 1.0, np.where(either, 0.0, r.clip(0, 1)))
    return torch.as_tensor(r, dtype=torch.float32)


class Gate(Shaping):
    """State shaping with a learned gate per dim, as its :class:`GateSpec` says; a preset is a subclass naming its
    ``name``, ``label`` and ``spec``. ``sources`` holds SE's demonstration states and those of every other expert the
    spec reads (SE's alone for a finished run's D, whose state holds what the others gave)."""

    paper, needs_sa = False, True
    spec: ClassVar[GateSpec]
    FIT_ONLY: ClassVar[tuple[str, ...]] = ("gate", "domain", "probe")
    """The parameters :meth:`fit` trains (by name prefix); the discriminator's loss trains the rest."""

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls.settle_at = cls.spec.settle_at

    def __init__(self, context: Context, sources: Sources):
        super().__init__(context, sources)
        spec, dim, hidden = self.spec, len(self.input_names()), context.disc.hidden
        L, M, sizes = context.expert_joints, context.agent_joints, context.sizes
        self.gate = nn.Parameter(torch.full((dim,), spec.init))
        self.domain = PerDimClassifier(dim, hidden) if spec.test == "per-dim" else mlp(dim, hidden, 1)
        self.demo_states = self.norm(torch.as_tensor(flat_states(sources[L])).float())
        if spec.price == "probe":
            self.probe = mlp(dim, hidden, 1)
        self.gate_optimizer = torch.optim.Adam(
            [p for n, p in self.named_parameters() if n.startswith(self.FIT_ONLY)], lr=spec.lr)
        self.noise = torch.Generator().manual_seed(streams(context.seed, IMITATION_STREAMS)["gate"])
        self.movable = torch.ones(dim, dtype=torch.bool)
        if spec.compared == "se-expert":
            self.movable[self.shaper.inserted()] = False
        second = self.second_joints(L, sizes)
        seen = {j: flat_states(context.in_expert_layout(sources[j], j))
                for j in self.source_joints(L, M, sizes)[1:] if j in sources}
        self.second_states = self.norm(torch.as_tensor(seen[second]).float()) if second in seen else None
        if spec.blur:
            self.register_buffer("agreement", torch.ones(dim))
            for states in seen.values():  # none: a finished run's D, whose agreement its state holds
                self.agreement[:] = torch.minimum(self.agreement, experts_agreement(flat_states(sources[L]), states))
        if spec.bound:
            self.register_buffer("low", self.demo_states.min(0).values)
            self.register_buffer("high", self.demo_states.max(0).values)

    @classmethod
    def settings(cls) -> dict[str, float]:
        s = cls.spec
        price = {"KEEP_PRICE": s.keep_price} if s.price == "keep" else {"OPEN_PRICE": s.open_price}
        return {**price, "GATE_INIT": s.init, "GATE_LR": s.lr,
                **({"SETTLE_AT": s.settle_at} if s.settle_at is not None else {})}

    @classmethod
    def check(cls, context: Context, negatives: str, head: type[Head], aligner: type[Aligner] | None) -> None:
        s, L, slot, sizes = cls.spec, context.expert_joints, context.insert_slot, context.sizes
        if s.second_expert is not None and L + 1 > sizes[-1]:
            raise ValueError(f"{cls.name} reads the demonstrations of an expert of more joints than L: "
                             f"expert_joints={L} must be at most {sizes[-1] - 1}")
        if s.compared == "se-expert" and slot == "random":
            raise ValueError(f"{cls.name} shuts the dims its shaping inserts: insert_slot must name fixed slots, "
                             f"not 'random'")
        if s.positives == "experts" and head.uses_log_pi and negatives == "sa":
            raise ValueError(f"{cls.name} takes other experts' states as positives, whose actions π_SA cannot score: "
                             f"with {head.name} the negatives must include 'ta'")
        if s.settle_at is not None and negatives != "sa+ta":
            raise ValueError(f"{cls.name} learns SA and TA as its negatives until it settles, then TA alone: "
                             f"negatives must be 'sa+ta', got {negatives!r}")
        if s.settle_at is not None and aligner is not None:
            raise ValueError(f"{cls.name} stops SA when it settles, and {aligner.name} reads SA's features to the "
                             f"end: leave the aligner out")
        if s.other_experts:
            if not isinstance(slot, (int, np.integer)):
                raise ValueError(f"{cls.name} shapes every other body's expert of fewer joints as it shapes TA: "
                                 f"insert_slot must be one joint number, got {slot!r}")
            fewest = min(cls.other_joints(L, context.agent_joints, sizes) + (L,))
            room = context.layout_of(fewest).num_joints + 1  # a slot after its last joint at most
            if slot > room:
                raise ValueError(f"{cls.name} shapes the {fewest}-joint expert as it shapes TA: insert_slot={slot} "
                                 f"leaves no room for its {L - fewest} missing joints (at most {room})")

    @classmethod
    def second_joints(cls, expert_joints: int, sizes: range = REACHER_SIZES) -> int | None:
        return {None: None, "next": expert_joints + 1, "farthest": sizes[-1]}[cls.spec.second_expert]

    @classmethod
    def other_joints(cls, expert_joints: int, agent_joints: int, sizes: range = REACHER_SIZES) -> tuple[int, ...]:
        if not cls.spec.other_experts:
            return ()
        taken = {expert_joints, agent_joints, cls.second_joints(expert_joints, sizes)}
        return tuple(j for j in sizes if j not in taken)

    @classmethod
    def positive_joints(cls, expert_joints: int, agent_joints: int, sizes: range = REACHER_SIZES) -> tuple[int, ...]:
        return (cls.source_joints(expert_joints, agent_joints, sizes)[1:] if cls.spec.positives == "experts"
                else ())

    # --- what D and the gates read ---

    def gated(self, x: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """g·x + (1 − g)·ε on standardised states."""
        return g * x + (1 - g) * torch.randn(x.shape, generator=self.noise)

    def blurred(self, x: torch.Tensor) -> torch.Tensor:
        """r_d·x_d + √(1 − r_d²)·ε per dim (each dim first clamped to SE's range where the spec bounds it); x itself
        where the spec does not blur."""
        if not self.spec.blur:
            return x
        if self.spec.bound:
            x = torch.clamp(x, self.low, self.high)
        r = self.agreement
        return r * x + torch.sqrt(1 - r ** 2) * torch.randn(x.shape, generator=self.noise)

    def mask(self) -> torch.Tensor:
        """What f_η gets of each dim: all of it where the gate is more open than closed (and the dim movable), only
        noise elsewhere."""
        return (self.gate.detach() > 0).float() * self.movable

    def kept(self) -> torch.Tensor:
        return self.mask().bool()

    def seen(self, x: torch.Tensor) -> torch.Tensor:
        """What f_η gets of a batch of standardised states: each dim through its gate's :meth:`mask`, blurred."""
        return self.blurred(self.gated(x, self.mask()))

    def features(self, x: torch.Tensor, agent: AgentName) -> torch.Tensor:
        return self.f_eta(self.attended(self.seen(self.norm(x))))

    def discriminator_parameters(self) -> list[nn.Parameter]:
        return [p for n, p in self.named_parameters() if not n.startswith(self.FIT_ONLY)]

    # --- the gates' training ---

    def compared_states(self, x_sa: torch.Tensor, x_ta: torch.Tensor,
                        generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """The adversary's two groups (class 0, class 1), given a batch of SA's and one of TA's standardised next
        states: those, or SE's and the second expert's states, as many as SA's batch each."""
        if self.spec.compared == "sa-ta":
            return x_sa, x_ta
        if self.second_states is None:
            raise ValueError(f"{self.name} fits on a second expert's demonstrations: none were given")
        return tuple(x[torch.randint(x.shape[0], (x_sa.shape[0],), generator=generator)]  # type: ignore[return-value]
                     for x in (self.demo_states, self.second_states))

    def test_losses(self, zero: torch.Tensor, one: torch.Tensor) -> torch.Tensor:
        """The adversary's losses on a batch of gated states of each class, one per test; the gates get their
        gradient reversed."""
        d_0, d_1 = self.domain(grad_reverse(zero)), self.domain(grad_reverse(one))
        return (F.binary_cross_entropy_with_logits(d_0, torch.zeros_like(d_0), reduction="none")
                + F.binary_cross_entropy_with_logits(d_1, torch.ones_like(d_1), reduction="none")).mean(0)

    def test_weights(self) -> torch.Tensor | float:
        """How much each test counts in the gates' loss: alike, or 1 − r_d."""
        return 1 - self.agreement if self.spec.weighting == "disagreement" else 1.0

    def price(self, g: torch.Tensor, x_sa: torch.Tensor,
              generator: torch.Generator) -> tuple[torch.Tensor, dict[str, float]]:
        """What the gates g pay besides the adversary's loss, given a batch of SA's standardised next states."""
        if self.spec.price == "keep":
            return self.spec.keep_price * (1 - g).sum(), {}
        i_se = torch.randint(self.demo_states.shape[0], (x_sa.shape[0],), generator=generator)
        p_se = self.probe(self.blurred(self.gated(self.demo_states[i_se], g))).squeeze(-1)
        p_sa = self.probe(self.blurred(self.gated(x_sa, g))).squeeze(-1)
        probe = (F.binary_cross_entropy_with_logits(p_se, torch.ones_like(p_se))
                 + F.binary_cross_entropy_with_logits(p_sa, torch.zeros_like(p_sa)))
        return probe + self.spec.open_price * g.sum(), {"gate_probe_loss": probe.item()}

    def fit(self, sa: Rollout | None, ta: Rollout, generator: torch.Generator) -> dict[str, float]:
        """``disc.steps`` minibatch steps of the adversary, the probe and, reversed, the gates; once settled (no SA
        rollouts) the gates stay as they are."""
        if sa is None:
            nan = float("nan")
            return {"gate_domain_loss": nan, **({"gate_probe_loss": nan} if self.spec.price == "probe" else {}),
                    **self.gate_values()}
        c = self.context.disc
        x_sa = self.norm(self.prepare(flat_states(sa.next_obs), "sa"))
        x_ta = self.norm(self.prepare(flat_states(ta.next_obs), "ta", ta.episode.reshape(-1)))
        b = min(c.batch_size, x_ta.shape[0])
        for _ in range(c.steps):
            i_sa, i_ta = (torch.randint(x.shape[0], (b,), generator=generator) for x in (x_sa, x_ta))
            g = torch.sigmoid(self.gate)
            tests = self.test_losses(*(self.gated(x, g) for x in self.compared_states(x_sa[i_sa], x_ta[i_ta],
                                                                                       generator)))
            paid, paid_metrics = self.price(g, x_sa[i_sa], generator)
            loss = (self.test_weights() * tests).sum() + paid
            self.gate_optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.gate_optimizer.step()
        return {"gate_domain_loss": tests.mean().item(), **paid_metrics, **self.gate_values()}

    def gate_values(self) -> dict[str, float]:
        """The ``gate[dim]`` columns: σ(w) per dim."""
        return {f"gate[{n}]": float(v) for n, v in zip(self.input_names(), torch.sigmoid(self.gate.detach()))}

    def get_extra_state(self) -> dict:
        return {"shaper": self.shaper.rng_state(), "noise": self.noise.get_state(),
                "optimizer": self.gate_optimizer.state_dict()}

    def set_extra_state(self, state: dict) -> None:
        self.shaper.set_rng_state(state["shaper"])
        self.noise.set_state(state["noise"])
        self.gate_optimizer.load_state_dict(state["optimizer"])


class LearnedGate(Gate):
    """The paper's setting, not told the layout: the gates shut what tells SA's states from TA's, dim by dim, and pay
    for each dim they shut; they keep the dims on which the two bodies look alike."""

    name, label, spec = "gate", "{head}+StateShaping+learned gate", GateSpec()


class StepwiseGate(Gate):
    """Several experts (the paper's future work): reading the demonstrations of the expert of the most joints and of
    every other body's expert, the gates shut what tells SE from the farthest expert dim by dim, each test weighed
    by how little the experts agree on the dim at the same step; the probe keeps what tells SE from SA. D's positives
    are every expert's transitions; D reads each dim within SE's range, blurred by the least agreement; the gates
    settle half-way, after which TA alone is D's negatives."""

    name, label = "experts-stepwise-gate", "{head}+StateShaping+stepwise bounded all-experts gate"
    setting = "several experts"
    spec = GateSpec(compared="se-expert", price="probe", second_expert="farthest", other_experts=True,
                    positives="experts", blur=True, bound=True, weighting="disagreement", settle_at=0.5)
