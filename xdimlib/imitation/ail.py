"""Cross-dimension adversarial imitation (paper sections III–V, eq. (1)–(11), (16)–(17), Fig. 3).

Three streams: the source expert's demonstrations D_SE (L joints), the source agent π_SA (L joints)
and TA, the paper's target agent π_TA (M ≤ L joints), both PPO learners trained concurrently. The
method's feature extractor maps each agent's states to features; its head (GAIL or AIRL) tells SE
from the negatives on those features (SA in the paper; TA's own transitions, or both, beyond it);
an optional aligner adds DANN or MMD between SA's and TA's features. TA has no expert: it is
rewarded through the same head on its own features (a head that is not adversarial, GWIL, rewards
TA's episodes directly). The components live in ``methods``; this module assembles and trains them.

Rewards (paper section V): SA gets −log(1 − D) = softplus(logit) in both algorithms (the paper's
choice; AIRL codes often use f − log π, but SA only generates the discriminator's negatives here,
and the paper's rule keeps GAIL and AIRL comparable). TA gets the head's TA reward: −log(1 − D)
under GAIL and r_φ(z_{t+1}) under AIRL. An optional action prior adds −c·Σa² to both.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..core import options
from ..core.seeds import IMITATION_STREAMS, streams, torch_seeded
from ..core.storage import save_checkpoint
from ..learn.evaluate import EVAL_EPISODES, SELECT_SEED, evaluate
from ..learn.ppo import PPO, PPOConfig, Rollout, policy_fn
from ..sim.families import get_family
from ..sim.shaping import SlotSpec, ValueSpec, check_value, resolve_slots
from .methods import ALIGNERS, EXTRACTORS, AgentName, Context, DiscConfig, Method, parse_method

NEGATIVES = ("sa", "ta", "sa+ta")
"""Whose transitions the discriminator learns as its negatives: SA's (the paper's scheme), TA's own (beyond
the paper: D then scores the states TA reaches, not an extrapolation from SA's), or both."""

OUTCOMES = {"reacher": "final_distance", "swimmer": "forward_distance"}
"""Each task family's outcome beside the return (a field of its ``evaluate`` score): how close the reacher's
fingertip ends to the target, how far the swimmer's centre of mass travels forward."""

OTHER_DEMOS = ("paired", "own")
"""How other bodies' experts are demonstrated (``AILConfig.other_demos``)."""

LATER_FIELDS = {"expert_seed": 0, "other_demos": "paired", "family": "reacher", "eval_episodes": EVAL_EPISODES}
"""AILConfig's fields added after runs were cached, with the defaults those runs had (``AILConfig.to_dict``)."""


class Demonstrations(Protocol):
    """An expert's demonstrations as the trainer reads them (``experts.Demos`` is one): arrays (episodes, steps, ...)."""

    obs: np.ndarray
    next_obs: np.ndarray
    actions: np.ndarray


@dataclasses.dataclass(frozen=True)
class AILConfig:
    """One cross-dimension imitation run: everything that changes its result."""

    method: str = "airl+shaping"
    """Head + extractor [+ aligner], e.g. 'gail+shaping+mmd', 'airl+cca', 'airl+ae', 'gail+common'."""
    expert_joints: int = 3
    """L: the size of the source expert's and source agent's body (a reacher's joints, a swimmer's links)."""
    agent_joints: int = 2
    """M ≤ L: the size of TA's body (M = L is same-dimension imitation)."""
    insert_slot: SlotSpec = 1
    """Where state shaping inserts v: a joint slot (1-based), a tuple of L − M slots, or 'random'."""
    insert_value: ValueSpec = 0.0
    """What state shaping inserts: a number, 'fixed-random' (U(0,1) once per run) or 'random' (per state)."""
    attention: bool = False
    """Learn the attention vector b of eq. (16)–(17); f_η sees softmax(b) ⊙ s."""
    action_prior: float = 0.0
    """c of the optional −c·Σa² added to the learned rewards (0: pure imitation, paper-faithful)."""
    negatives: str = "sa"
    """The discriminator's negatives (one of NEGATIVES)."""
    steps: int = 1_500_000
    """Env steps per agent (SA and TA each)."""
    seed: int = 0
    """The run's seed: every random draw comes from its streams (``seeds.IMITATION_STREAMS``)."""
    expert_seed: int = 0
    """The draw of every expert the run reads, SE's, the other bodies' and TA's reference (each trained with this
    seed): 0 in every table; the confirmatory protocol draws new ones."""
    other_demos: str = "paired"
    """How the other bodies' experts a method reads are demonstrated: 'paired', on SE's demonstration targets (one
    demonstration seed: step t of episode e has the same target in every body's demonstrations); 'own', each body on
    targets of its own, so that no step of one body's demonstrations pairs with a step of another's."""
    family: str = "reacher"
    """The task family of every body (``sim.families``): the paper's reachers, or swimmers."""
    curve_points: int = 20
    """Evaluations of TA over the run (the learning curves)."""
    curve_episodes: int = 20
    """Episodes of each curve point, on the selection targets."""
    eval_episodes: int = EVAL_EPISODES
    """Held-out episodes TA and SA are scored on at the end (the budget's, ``Budget.eval_episodes_for``)."""
    checkpoints: int = 5
    """Resumable checkpoints over the run (a resumed run loses at most 1/checkpoints of it)."""
    ppo: PPOConfig = PPOConfig()
    disc: DiscConfig = DiscConfig()

    @property
    def components(self) -> Method:
        return parse_method(self.method)

    @property
    def context(self) -> Context:
        """What the run tells its method's components."""
        return Context(self.expert_joints, self.agent_joints, self.insert_slot, self.insert_value, self.attention,
                       self.seed, self.ppo.gamma, self.disc, self.family)

    @property
    def source_joints(self) -> tuple[int, ...]:
        """The bodies whose experts' demonstrations the run reads: SE's first, then any the extractor reads too."""
        return self.components.extractor.source_joints(self.expert_joints, self.agent_joints,
                                                      get_family(self.family).sizes)

    def validate(self) -> None:
        """Fail before any training, naming the field."""
        method = parse_method(self.method)
        family = get_family(self.family)
        L = family.check_size(self.expert_joints, "expert_joints")
        M = family.check_size(self.agent_joints, "agent_joints")
        if M > L:
            raise ValueError(f"agent_joints={M} must not exceed expert_joints={L}")
        resolve_slots(self.insert_slot, L, M, family.layout_class())
        method.extractor.check(self.context, self.negatives, method.head, method.aligner)
        check_value(self.insert_value)
        if self.negatives not in NEGATIVES:
            raise ValueError(f"negatives must be one of {', '.join(NEGATIVES)}, got {self.negatives!r}")
        options.steps(self.steps)
        options.seed(self.seed)
        options.seed(self.expert_seed, "expert_seed")
        if self.other_demos not in OTHER_DEMOS:
            raise ValueError(f"other_demos must be one of {', '.join(OTHER_DEMOS)}, got {self.other_demos!r}")
        if self.other_demos != "paired" and len(self.source_joints) == 1:
            raise ValueError(f"other_demos={self.other_demos!r} means nothing for {self.method}: it reads no other "
                             "body's expert")
        for name in ("curve_points", "curve_episodes", "eval_episodes", "checkpoints"):
            options.positive_int(getattr(self, name), name)
        if self.attention and not method.extractor.shared:
            shared = ", ".join(n for n, e in EXTRACTORS.items() if e.shared)
            raise ValueError(f"attention needs a shared extractor ({shared}), not {method.extractor.name!r}")
        options.action_prior(self.action_prior)
        if method.extractor.paired and self.ppo.num_envs < 2:
            raise ValueError(f"{method.extractor.name} needs time-aligned SA/TA pairs: ppo.num_envs must be ≥ 2")
        if not method.head.adversarial and self.negatives != "sa":
            raise ValueError(f"negatives means nothing for {self.method}: it has no discriminator (leave it 'sa')")
        if not method.head.adversarial and self.ppo.num_steps != family.episode_steps:
            raise ValueError(f"{method.head.name} rewards whole episodes: ppo.num_steps must be "
                             f"{family.episode_steps}, got {self.ppo.num_steps}")
        self.ppo.validate()

    def to_dict(self) -> dict:
        """The config as JSON; a field added after runs were cached (``LATER_FIELDS``) is left out at its default,
        so that those runs keep their keys."""
        d = {k: v for k, v in dataclasses.asdict(self).items() if k not in LATER_FIELDS or v != LATER_FIELDS[k]}
        d["insert_slot"] = list(d["insert_slot"]) if isinstance(d["insert_slot"], tuple) else d["insert_slot"]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "AILConfig":
        slot = d["insert_slot"]
        return cls(**{**d, "insert_slot": tuple(slot) if isinstance(slot, list) else slot,
                      "ppo": PPOConfig(**d["ppo"]), "disc": DiscConfig(**d["disc"])})


def trains_source_agent(config: AILConfig) -> bool:
    """Whether a term of the method needs SA: as the discriminator's negatives, for an aligner (SA's features
    against TA's) or for an extractor fitted on SA's rollouts. Without one, no SA env steps are taken."""
    method = config.components
    return ((method.head.adversarial and "sa" in config.negatives.split("+")) or method.aligner is not None
            or method.extractor.paired or method.extractor.needs_sa)


def source_agent_share(config: AILConfig) -> float:
    """SA's env steps over a run as a share of TA's: 0 where no term needs SA, the extractor's ``settle_at`` where
    it settles (SA stops there), else 1."""
    if not trains_source_agent(config):
        return 0.0
    settle_at = config.components.extractor.settle_at
    return 1.0 if settle_at is None else settle_at


def run_env_steps(config: AILConfig) -> int:
    """Every env step a run takes: TA's and SA's share of as many (what ``xdim plan`` and a sweep's progress count)."""
    return round(config.steps * (1 + source_agent_share(config)))


def run_couplings(config: AILConfig) -> int:
    """The episodes a run rewards one by one: TA's every episode where the head is not adversarial (GWIL's
    Gromov-Wasserstein couplings, which ``xdim plan`` counts beside the env steps), else none."""
    if config.components.head.adversarial:
        return 0
    rollouts = -(-config.steps // config.ppo.batch_size)  # whole rollouts of whole episodes, to ``steps`` or past it
    return rollouts * config.ppo.num_envs


class Discriminator(nn.Module):
    """The method's feature extractor, head and aligner (Fig. 3), with one optimiser for what the
    discriminator's loss trains."""

    def __init__(self, config: AILConfig, sources: Mapping[int, np.ndarray]):
        """``sources``: each body's expert's demonstration states by joints, SE's and any other the extractor reads
        (SE's alone for a finished run's D, whose state holds what the others gave)."""
        super().__init__()
        method, context = config.components, config.context
        self.config = config
        self.extractor = method.extractor(context, sources)
        self.head = method.head(self.extractor.out_dim, context)
        self.aligner = method.aligner(self.extractor.out_dim, context) if method.aligner else None
        params = self.extractor.discriminator_parameters() + [
            p for m in (self.head, self.aligner) if m is not None for p in m.parameters()]
        self.optimizer = torch.optim.Adam(params, lr=config.disc.learning_rate) if params else None

    def logits(self, x: torch.Tensor, x_next: torch.Tensor, log_pi: torch.Tensor, agent: AgentName) -> torch.Tensor:
        """Logit of D (expert is one) for an agent's prepared transitions; ``log_pi``: log π(a|s) of the
        policy that acted (read by AIRL only)."""
        return self.head.logits(lambda s: self.extractor.features(s, agent), x, x_next, log_pi)

    def reward(self, x: torch.Tensor, x_next: torch.Tensor, log_pi: torch.Tensor, agent: AgentName) -> torch.Tensor:
        """SA: −log(1 − D). TA: the head's TA reward (−log(1 − D) for GAIL, r_φ(z_{t+1}) for AIRL)."""
        if agent == "ta":
            return self.head.ta_reward(lambda s: self.extractor.features(s, agent), x, x_next)
        return F.softplus(self.logits(x, x_next, log_pi, agent))

    def get_extra_state(self) -> dict:
        return self.optimizer.state_dict() if self.optimizer else {}

    def set_extra_state(self, state: dict) -> None:
        if self.optimizer:
            self.optimizer.load_state_dict(state)


def _flat(a: np.ndarray | torch.Tensor) -> torch.Tensor:
    a = torch.as_tensor(a)
    return a.reshape(-1, a.shape[-1]) if a.ndim == 3 else a.reshape(-1)


@dataclasses.dataclass(frozen=True)
class Transitions:
    """One agent's transitions of an iteration, prepared for the extractor and flat: what D and the rewards read."""

    agent: AgentName
    s: torch.Tensor
    s_next: torch.Tensor
    log_pi: torch.Tensor
    """log π(a|s) under the policy that acted."""

    @classmethod
    def of(cls, rollout: Rollout, agent: AgentName, extractor) -> "Transitions":
        episode = rollout.episode if agent == "ta" else None
        return cls(agent, _flat(extractor.prepare(rollout.obs, agent, episode)),
                   _flat(extractor.prepare(rollout.next_obs, agent, episode)), _flat(rollout.log_probs))


class AILTrainer:
    """TA's (and, where a term needs it, SA's) PPO learner and the discriminator; :meth:`iterate` runs one round.

    SA is trained only where a term of the method needs it: as the discriminator's negatives, for an
    aligner (SA's features against TA's) or for an extractor fitted on SA/TA pairs; otherwise no SA
    env steps are taken; an extractor that settles (``settle_at``) stops SA there, and TA alone is then the
    negatives. A head that is not adversarial (GWIL) has no discriminator update: it rewards TA's whole
    episodes (one per env and rollout) against the demonstrations. It is a trainer of the run loop
    (``runloop.train``): ``steps`` is TA's env steps (the schedule's clock), ``env_steps`` all agents'.
    """

    eval_columns: tuple[str, ...]
    """A learning-curve point's columns: TA's return and the task's outcome (``OUTCOMES``)."""

    def __init__(self, config: AILConfig, sources: Mapping[int, Demonstrations]):
        """``sources``: the demonstrations of SE (``config.expert_joints``) and of every other body's expert the method
        reads (``config.source_joints``), by joints."""
        config.validate()
        self.config = config
        family = get_family(config.family)
        self.outcome = OUTCOMES[family.name]
        self.eval_columns = ("ta_eval_return", f"ta_eval_{self.outcome}")
        method = config.components
        L, M, K = config.expert_joints, config.agent_joints, config.ppo.num_envs
        wanted = config.source_joints
        if sorted(sources) != sorted(wanted):
            raise ValueError(f"{config.method} reads the demonstrations of the experts of {', '.join(map(str, wanted))} "
                             f"joints, given those of {', '.join(map(str, sorted(sources))) or 'none'}")
        for j, d in sources.items():
            if d.obs.shape[-1] != family.make_layout(j).dim:
                raise ValueError(f"the {j}-{family.unit[:-1]} expert's demos have states of width "
                                 f"{d.obs.shape[-1]}, expected {family.make_layout(j).dim}")
            if d.next_obs.shape != d.obs.shape:
                raise ValueError(f"the {j}-joint expert's demos have next states shaped {d.next_obs.shape}, its "
                                 f"states {d.obs.shape}")
        self.negatives: tuple[AgentName, ...] = tuple(config.negatives.split("+"))  # type: ignore[assignment]
        needs_sa = trains_source_agent(config)
        # AIRL's D = exp f / (exp f + π(a|s)) needs the negatives' policy on SE's actions: only π_SA can
        # score L-joint actions, so with TA among the negatives the logit is f alone (state-only AIRL)
        self.use_log_pi = method.head.uses_log_pi and self.negatives == ("sa",)
        seeds = streams(config.seed, IMITATION_STREAMS)
        # one env stream for SA and TA: env k of both sees the same targets, so rollouts pair up in time
        self.sa = PPO(family.make_batched(K, L), config.ppo, seeds["sa"], config.steps,
                      env_seed=seeds["envs"]) if needs_sa else None
        self.ta = PPO(family.make_batched(K, M), config.ppo, seeds["ta"], config.steps, env_seed=seeds["envs"])
        se = sources[L]
        self.se_obs, self.se_next = _flat(se.obs).float(), _flat(se.next_obs).float()
        self.se_actions = _flat(se.actions).float()
        self.se_shape = se.obs.shape[:2]  # (episodes, steps)
        context = config.context
        for j in method.extractor.positive_joints(L, M, family.sizes):  # other experts' transitions, in SE's layout, join SE's
            self.se_obs = torch.cat([self.se_obs, _flat(context.in_expert_layout(sources[j].obs, j)).float()])
            self.se_next = torch.cat([self.se_next, _flat(context.in_expert_layout(sources[j].next_obs, j)).float()])
        with torch_seeded(seeds["discriminator"]):
            self.disc = Discriminator(config, {j: d.obs for j, d in sources.items()})
        self.generator = torch.Generator().manual_seed(seeds["minibatches"])
        self.iteration = 0

    @property
    def steps(self) -> int:
        return self.ta.steps

    @property
    def env_steps(self) -> int:
        return self.ta.steps + (self.sa.steps if self.sa else 0)

    @property
    def settled(self) -> bool:
        """Whether the extractor has settled (``FeatureExtractor.settle_at``): SA then stays still and TA alone is
        the negatives."""
        settle_at = self.disc.extractor.settle_at
        return settle_at is not None and self.steps >= settle_at * self.config.steps

    def _update_discriminator(self, sa: Transitions | None, ta: Transitions) -> dict[str, float]:
        """``disc.steps`` minibatch steps of the logistic loss (SE is one, the negatives zero, the negatives'
        terms averaged) plus the aligner's term. Without SA's transitions (settled) the negatives are TA's."""
        c, disc, use_log_pi = self.config.disc, self.disc, self.use_log_pi
        se_logp = (torch.as_tensor(self.sa.log_prob_of(self.se_obs.numpy(), self.se_actions.numpy()))
                   if use_log_pi else None)
        negatives = [sa if agent == "sa" else ta for agent in self.negatives if agent == "ta" or sa is not None]
        stats = {k: float("nan") for a in ALIGNERS.values() for k in a.stats}
        n_se, b = self.se_obs.shape[0], min(c.batch_size, ta.s.shape[0])
        zero = torch.zeros(b)
        for _ in range(c.steps):
            index = [torch.randint(t.s.shape[0], (b,), generator=self.generator) for t in negatives]
            i_se = torch.randint(n_se, (b,), generator=self.generator)
            logit_se = disc.logits(self.se_obs[i_se], self.se_next[i_se], se_logp[i_se] if use_log_pi else zero, "se")
            logits = [disc.logits(t.s[i], t.s_next[i], t.log_pi[i] if use_log_pi else zero, t.agent)
                      for t, i in zip(negatives, index)]
            loss = F.binary_cross_entropy_with_logits(logit_se, torch.ones(b)) + sum(
                F.binary_cross_entropy_with_logits(logit, torch.zeros(b)) for logit in logits) / len(logits)
            stats.update(disc_loss=loss.item(), acc_expert=float((logit_se > 0).float().mean()),
                         acc_agent=float(torch.cat(logits).lt(0).float().mean()))
            if disc.aligner is not None:
                i_sa = (index[self.negatives.index("sa")] if "sa" in self.negatives
                        else torch.randint(sa.s.shape[0], (b,), generator=self.generator))
                i_ta = torch.randint(ta.s.shape[0], (b,), generator=self.generator)
                align, align_stats = disc.aligner.loss(disc.extractor.features(sa.s_next[i_sa], "sa"),
                                                       disc.extractor.features(ta.s_next[i_ta], "ta"))
                loss = loss + align
                stats.update(align_stats)
            if not torch.isfinite(loss):
                raise FloatingPointError(f"non-finite discriminator loss at iteration {self.iteration} "
                                         f"(step {self.steps})")
            disc.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            disc.optimizer.step()
        return stats

    def _rewards(self, t: Transitions, rollout: Rollout) -> np.ndarray:
        """The learned reward of an agent's transitions (plus the action prior), shaped (T, K)."""
        with torch.no_grad():
            log_pi = t.log_pi if self.use_log_pi else torch.zeros_like(t.log_pi)
            r = self.disc.reward(t.s, t.s_next, log_pi, t.agent).numpy().reshape(rollout.env_rewards.shape)
        return r.astype(np.float64) + self.config.action_prior * rollout.reward_ctrl

    def _episode_rewards(self, t: Transitions, rollout: Rollout) -> np.ndarray:
        """A non-adversarial head's rewards of TA's episodes (plus the action prior), shaped (T, K)."""
        with torch.no_grad():
            z_ta = self.disc.extractor.features(t.s_next, "ta").numpy().reshape(*rollout.env_rewards.shape, -1)
            z_se = self.disc.extractor.features(self.se_next, "se").numpy().reshape(*self.se_shape, -1)
        r = self.disc.head.episode_rewards(np.swapaxes(z_ta, 0, 1).astype(np.float64), z_se.astype(np.float64),
                                           self.iteration * rollout.env_rewards.shape[1]).T
        return r + self.config.action_prior * rollout.reward_ctrl

    def iterate(self) -> dict[str, float]:
        """One round: the agents collect, the extractor fits, the discriminator updates, the agents update."""
        extractor = self.disc.extractor
        sa = self.sa.collect() if self.sa and not self.settled else None
        ta = self.ta.collect()
        t_sa = Transitions.of(sa, "sa", extractor) if sa else None
        t_ta = Transitions.of(ta, "ta", extractor)
        stats = extractor.fit(sa, ta, self.generator)
        if self.disc.head.adversarial:
            stats.update(self._update_discriminator(t_sa, t_ta))
            r_ta = self._rewards(t_ta, ta)
        else:
            r_ta = self._episode_rewards(t_ta, ta)
        self.ta.update(ta, r_ta)
        stats.update(sa_return=float("nan"), sa_learned_reward=float("nan"))
        if sa is not None:
            r_sa = self._rewards(t_sa, sa)
            self.sa.update(sa, r_sa)
            stats.update(sa_return=sa.mean_episode_return(), sa_learned_reward=float(r_sa.mean()))
        self.iteration += 1
        stats.update(step=self.steps, ta_return=ta.mean_episode_return(),
                     **{f"ta_final_{self.ta.envs.progress}": float(ta.progress[-1].mean())},
                     ta_learned_reward=float(r_ta.mean()))
        att = extractor.attention_weights()
        if att is not None:
            stats.update({f"att[{n}]": float(a) for n, a in zip(extractor.input_names(), att)})
        return stats

    def evaluate(self) -> dict[str, float]:
        """A learning-curve point: TA's deterministic policy on ``curve_episodes`` selection targets."""
        c = self.config
        score = evaluate(policy_fn(self.ta.agent), c.agent_joints, c.curve_episodes, SELECT_SEED, c.family)
        return {"ta_eval_return": score.ret, f"ta_eval_{self.outcome}": getattr(score, self.outcome)}

    def finish(self, directory: Path) -> tuple[dict, list[str]]:
        """TA and SA scored on the held-out evaluation episodes (SA's NaN where no term trained it); the
        final state saved to ``final.pt``."""
        c = self.config
        ta = evaluate(policy_fn(self.ta.agent), c.agent_joints, c.eval_episodes, family=c.family).to_dict()
        sa = (evaluate(policy_fn(self.sa.agent), c.expert_joints, c.eval_episodes, family=c.family).to_dict()
              if self.sa else dict.fromkeys(ta, float("nan")))
        save_checkpoint(directory / "final.pt", {"trainer": self.state_dict()})
        return {**{f"ta_{k}": v for k, v in ta.items()}, **{f"sa_{k}": v for k, v in sa.items()}}, ["final.pt"]

    def progress(self, row: dict[str, float]) -> dict[str, str]:
        nan = float("nan")  # a head that is not adversarial reports no accuracies
        return {"ta": f"{row['ta_return']:.1f}", "sa": f"{row['sa_return']:.1f}",
                "acc": f"{row.get('acc_expert', nan):.2f}/{row.get('acc_agent', nan):.2f}"}

    def state_dict(self) -> dict:
        return {"sa": self.sa.state_dict() if self.sa else {}, "ta": self.ta.state_dict(), "disc": self.disc.state_dict(),
                "generator": self.generator.get_state(), "iteration": self.iteration}

    def load_state_dict(self, state: dict) -> None:
        if self.sa:
            self.sa.load_state_dict(state["sa"])
        self.ta.load_state_dict(state["ta"])
        self.disc.load_state_dict(state["disc"])
        self.generator.set_state(state["generator"])
        self.iteration = int(state["iteration"])
