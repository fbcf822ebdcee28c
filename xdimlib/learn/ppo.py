"""Clipped PPO with GAE (paper section V: γ = 0.995, λ = 0.97), in CleanRL's linear order.

The trainer is split into :meth:`PPO.collect` (one rollout of ``num_steps`` through the batched
vector env) and :meth:`PPO.update` (GAE and the clipped-surrogate epochs on rewards the caller
supplies), so the adversarial trainer can put a discriminator update between the two and
reward the policy with a learned reward. Episodes end by truncation only (50 steps): the value
of the true next state is bootstrapped there (Stable-Baselines3 does the same).

The paper does not give the policy: we use CleanRL's continuous-action agent, a Gaussian MLP
(two tanh layers of 64; the experts use 128 and γ = 0.98, see ``experts.EXPERT_PPO``) with a
state-independent log-std and a separate critic of the same shape, with running observation
normalisation (saved with the policy), return-based reward scaling, advantage normalisation and
gradient clipping.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from ..core.seeds import streams, torch_seeded
from ..sim.base import BatchedMujocoEnv
from ..sim.envs import clip_actions


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters. The paper gives γ and λ; the rest start from CleanRL's MuJoCo defaults,
    with the whole rollout as one minibatch (measured once each on 64-wide 2-joint experts at 1.5M steps:
    return −4.13 at ≈ 20k env-steps/s against −4.15 at 14.5k with minibatches of 800, lr 3e-4)."""

    num_envs: int = 64
    """Parallel arms; one rollout holds num_envs × num_steps transitions."""
    num_steps: int = 50
    """Steps per rollout and env (50 = one whole episode per env)."""
    gamma: float = 0.995
    """Discount factor (paper)."""
    gae_lambda: float = 0.97
    """GAE bias–variance trade-off (paper)."""
    learning_rate: float = 6e-4
    """Adam step size (with full-batch steps; CleanRL's 3e-4 is for minibatches of 64)."""
    anneal_lr: bool = True
    """Anneal the learning rate linearly to zero over ``total_steps``."""
    update_epochs: int = 10
    """Passes over each rollout."""
    minibatch_size: int = 3200
    """Transitions per gradient step (the whole rollout: the update is compute-bound, not overhead-bound)."""
    clip_coef: float = 0.2
    """PPO's surrogate clipping range."""
    ent_coef: float = 0.0
    """Entropy bonus weight."""
    vf_coef: float = 0.5
    """Value-loss weight."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip."""
    hidden: int = 64
    """Width of the two hidden layers of actor and critic."""
    init_log_std: float = -0.5
    """Initial log standard deviation of the Gaussian policy."""
    normalize_rewards: bool = True
    """Divide rewards by the running std of the discounted return (as gymnasium's NormalizeReward)."""
    torch_threads: int = 1
    """torch intra-op threads; tiny MLPs run fastest on one (measured: xdim bench ppo)."""

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    def validate(self) -> None:
        for name in ("num_envs", "num_steps", "update_epochs", "minibatch_size", "hidden", "torch_threads"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"PPOConfig.{name} must be a positive integer, got {value!r}")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"PPOConfig.{name} must lie in [0, 1], got {getattr(self, name)!r}")
        if self.learning_rate <= 0:
            raise ValueError(f"PPOConfig.learning_rate must be positive, got {self.learning_rate!r}")
        if self.minibatch_size > self.batch_size:
            raise ValueError(f"PPOConfig.minibatch_size={self.minibatch_size} exceeds the rollout of "
                             f"num_envs*num_steps={self.batch_size}")


def gae(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray, terminated: np.ndarray,
        episode_end: np.ndarray, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimation over a (T, K) rollout; returns (advantages, returns).

    δ_t = r_t + γ (1 − term_t) V(s_{t+1}) − V(s_t) and A_t = δ_t + γ λ (1 − end_t) A_{t+1}, where
    ``next_values`` holds V of the true next state (the final state at a truncation, which is
    therefore bootstrapped) and ``episode_end`` (terminated or truncated) cuts the recursion.
    """
    T = rewards.shape[0]
    advantages = np.zeros_like(rewards, dtype=np.float64)
    delta = rewards + gamma * (1.0 - terminated) * next_values - values
    carry = 1.0 - episode_end
    last = np.zeros(rewards.shape[1:], dtype=np.float64)
    for t in range(T - 1, -1, -1):
        last = delta[t] + gamma * lam * carry[t] * last
        advantages[t] = last
    return advantages, advantages + values


class RunningMeanStd(nn.Module):
    """Running mean and variance (Chan et al.'s parallel update), kept as buffers so it saves with the model."""

    def __init__(self, shape: tuple[int, ...] = ()):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    def update(self, x: np.ndarray) -> None:
        x = torch.as_tensor(x, dtype=torch.float64).reshape(-1, *self.mean.shape)
        batch_mean, batch_var, n = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta, total = batch_mean - self.mean, self.count + n
        self.mean += delta * n / total
        self.var.copy_((self.var * self.count + batch_var * n + delta**2 * self.count * n / total) / total)
        self.count.fill_(total)


class TanhMLP(nn.Module):
    """``W3 tanh(W2 tanh(W1 x + b1) + b2) + b3`` (CleanRL's orthogonal initialisation), computed as
    tanh(z) = 2σ(2z) − 1 with the factor 2 and the −1 folded into the neighbouring affine maps: one sigmoid pass
    per hidden layer. The same function as ``nn.Sequential(Linear, Tanh, Linear, Tanh, Linear)``, cheaper on the
    portable code paths, where ``torch.tanh`` runs MKL's AVX2 tanh at about three times a sigmoid's cost
    (``core.numerics``)."""

    def __init__(self, inputs: int, hidden: int, out: int, gain: float):
        super().__init__()
        self.layers = nn.ModuleList([nn.Linear(inputs, hidden), nn.Linear(hidden, hidden), nn.Linear(hidden, out)])
        for layer, g in zip(self.layers, (math.sqrt(2), math.sqrt(2), gain)):
            nn.init.orthogonal_(layer.weight, g)
            nn.init.zeros_(layer.bias)

    def folded(self) -> tuple[torch.Tensor, ...]:
        """The layers' weights and biases with tanh's factor and offset folded in, as :func:`folded_mlp` takes them:
        σ(2 z1) = σ(2 W1 x + 2 b1); 2 z2 = 4 W2 s + 2 (b2 − W2 1) with s = σ(2 z1); out = 2 W3 s + (b3 − W3 1).
        The scalings fall on the (small) parameters, so that autograd scales no activation-sized gradient."""
        l1, l2, l3 = self.layers
        return (2 * l1.weight, 2 * l1.bias, 4 * l2.weight, 2 * (l2.bias - l2.weight.sum(1)),
                2 * l3.weight, l3.bias - l3.weight.sum(1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return folded_mlp(self.folded(), x)


def folded_mlp(folded: tuple[torch.Tensor, ...], x: torch.Tensor) -> torch.Tensor:
    """A :class:`TanhMLP` on ``x`` (any leading dims) from its :meth:`TanhMLP.folded` parameters (folded once per
    rollout where the parameters do not change: the rollout loop)."""
    w1, b1, w2, b2, w3, b3 = folded
    flat = x.reshape(-1, x.shape[-1])
    s = torch.addmm(b1, flat, w1.t()).sigmoid_()
    s = torch.addmm(b2, s, w2.t()).sigmoid_()
    out = torch.addmm(b3, s, w3.t())
    return out.reshape(*x.shape[:-1], out.shape[-1])


class Agent(nn.Module):
    """Gaussian MLP policy with state-independent log-std, and a critic; inputs normalised by ``obs_rms``."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: int = 64, init_log_std: float = -0.5):
        super().__init__()
        self.obs_rms = RunningMeanStd((obs_dim,))
        self.actor = TanhMLP(obs_dim, hidden, act_dim, 0.01)
        self.critic = TanhMLP(obs_dim, hidden, 1, 1.0)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))

    def normalizer(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, 1/std) of the observation statistics, as float32."""
        return self.obs_rms.mean.float(), self.obs_rms.var.add(1e-8).rsqrt().float()

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        mean, inv_std = self.normalizer()
        return ((obs - mean) * inv_std).clamp(-10.0, 10.0)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(self.normalize(obs)).squeeze(-1)

    def log_prob(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """log π(a|s) of raw observations."""
        return gaussian_log_prob(self.actor(self.normalize(obs)), self.log_std, actions)

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Actions for a batch of raw observations (the mean when ``deterministic``)."""
        x = torch.as_tensor(obs, dtype=torch.float32)
        mean = self.actor(self.normalize(x))
        return (mean if deterministic else mean + self.log_std.exp() * torch.randn_like(mean)).numpy()


def policy_fn(agent: Agent) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic (mean-action) policy of an agent, as ``evaluate.evaluate`` takes it."""
    return lambda obs: agent.act(obs, deterministic=True)


LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """log N(a; mean, exp(log_std)²) of a diagonal Gaussian, summed over action dims."""
    return (-0.5 * ((actions - mean) / log_std.exp()).pow(2) - log_std - LOG_SQRT_2PI).sum(-1)


@dataclasses.dataclass
class Rollout:
    """One rollout of T steps × K envs. ``next_obs`` is the true next state (the final one at a truncation)."""

    obs: np.ndarray
    """(T, K, D) raw observations s_t."""
    next_obs: np.ndarray
    """(T, K, D) raw observations s_{t+1}."""
    actions: np.ndarray
    """(T, K, A) sampled (unclipped) actions."""
    log_probs: np.ndarray
    """(T, K) log π(a_t|s_t) under the policy that acted."""
    env_rewards: np.ndarray
    """(T, K) the true reward of the env (for logging, or for training experts)."""
    reward_ctrl: np.ndarray
    """(T, K) −Σa² of the applied (clipped) action."""
    progress: np.ndarray
    """(T, K) how far the task has come after the step (the env's ``progress`` key of ``info``: the reacher's
    fingertip–target distance, the swimmer's front x)."""
    terminated: np.ndarray
    """(T, K) true terminal states (never, in the reacher; kept for a general GAE)."""
    episode_end: np.ndarray
    """(T, K) episode ended here (terminated or truncated)."""
    episode: np.ndarray
    """(T, K) a run-wide episode id of every transition (state shaping's 'random' slot uses it)."""

    @property
    def num_transitions(self) -> int:
        return int(np.prod(self.env_rewards.shape))

    def episode_returns(self) -> np.ndarray:
        """True returns of the episodes that ended in this rollout (those that started in it, too)."""
        return episode_sums(self.env_rewards, self.episode_end)

    def mean_episode_return(self) -> float:
        """Mean of :meth:`episode_returns`; NaN when no episode ended (a rollout shorter than an episode)."""
        ended = self.episode_returns()
        return float(ended.mean()) if len(ended) else float("nan")


def episode_sums(values: np.ndarray, episode_end: np.ndarray) -> np.ndarray:
    """Per-episode sums of a (T, K) array over the episodes that end inside it (and start at t = 0 or after an end)."""
    sums, acc = [], np.zeros(values.shape[1])
    started = np.ones(values.shape[1], dtype=bool)
    for t in range(values.shape[0]):
        acc += values[t]
        done = episode_end[t].astype(bool)
        sums.extend(acc[done & started])
        acc[done] = 0.0
        started |= done
    return np.asarray(sums)


class PPO:
    """One PPO learner on a batched env: ``collect`` a rollout, then ``update`` with given rewards."""

    def __init__(self, envs: BatchedMujocoEnv, config: PPOConfig, seed: int, total_steps: int,
                 env_seed: int | None = None):
        """``seed``: the learner's stream (split into the network initialisation and the action noise and
        minibatch order); ``env_seed``: the envs' (default: ``seed``)."""
        config.validate()
        if envs.num_envs != config.num_envs:
            raise ValueError(f"envs has {envs.num_envs} arms but PPOConfig.num_envs={config.num_envs}")
        torch.set_num_threads(config.torch_threads)
        self.envs, self.config, self.total_steps = envs, config, int(total_steps)
        init_seed, noise_seed = streams(seed, ("init", "noise")).values()
        self.generator = torch.Generator().manual_seed(noise_seed)
        obs_dim = envs.single_observation_space.shape[0]
        act_dim = envs.single_action_space.shape[0]
        with torch_seeded(init_seed):
            self.agent = Agent(obs_dim, act_dim, config.hidden, config.init_log_std)
        self.optimizer = torch.optim.Adam(self.agent.parameters(), lr=config.learning_rate, eps=1e-5,
                                          fused=True)
        self.return_rms = RunningMeanStd(())
        self._discounted = np.zeros(config.num_envs)
        self.steps = 0
        self.episodes = 0
        self._episode = np.arange(config.num_envs)
        self._obs, _ = envs.reset(seed=seed if env_seed is None else env_seed)

    def collect(self) -> Rollout:
        """Step every env ``num_steps`` times with the current stochastic policy."""
        c, envs = self.config, self.envs
        T, K = c.num_steps, c.num_envs
        D, A = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
        obs, next_obs = np.zeros((T, K, D), np.float32), np.zeros((T, K, D), np.float32)
        actions, log_probs = np.zeros((T, K, A), np.float32), np.zeros((T, K), np.float32)
        rewards, ctrl, progress = np.zeros((T, K)), np.zeros((T, K)), np.zeros((T, K))
        terminated, ends, episode = np.zeros((T, K)), np.zeros((T, K)), np.zeros((T, K), np.int64)
        std = self.agent.log_std.detach().exp()
        noise = torch.randn((T, K, A), generator=self.generator)
        # a = μ + σ·ε, so log π(a|s) = Σ(−ε²/2 − log σ − log √(2π)), computed without a network call
        log_probs[:] = (-0.5 * noise.pow(2) - self.agent.log_std.detach() - LOG_SQRT_2PI).sum(-1).numpy()
        mean, inv_std = self.agent.normalizer()
        with torch.no_grad():
            actor = self.agent.actor.folded()  # the policy does not change within a rollout
            for t in range(T):
                x = ((torch.from_numpy(self._obs) - mean) * inv_std).clamp_(-10.0, 10.0)
                actions[t] = (folded_mlp(actor, x) + std * noise[t]).numpy()
                obs[t], episode[t] = self._obs, self._episode
                o, r, term, trunc, info = envs.step(clip_actions(actions[t]))
                rewards[t], ctrl[t], progress[t], terminated[t] = r, info["reward_ctrl"], info[envs.progress], term
                end = term | trunc
                ends[t] = end
                next_obs[t] = o
                if end.any():
                    next_obs[t, end] = info["final_obs"][end]
                    self._episode[end] = self.episodes + K + np.arange(int(end.sum()))
                    self.episodes += int(end.sum())
                self._obs = o
        self.steps += T * K
        return Rollout(obs, next_obs, actions, log_probs, rewards, ctrl, progress, terminated, ends, episode)

    def _scale(self, rewards: np.ndarray, episode_end: np.ndarray) -> np.ndarray:
        """Divide rewards by the running std of the discounted return (NormalizeReward's rule)."""
        if not self.config.normalize_rewards:
            return rewards
        returns = np.zeros_like(rewards)
        for t in range(rewards.shape[0]):
            self._discounted = self._discounted * self.config.gamma + rewards[t]
            returns[t] = self._discounted
            self._discounted = np.where(episode_end[t] > 0, 0.0, self._discounted)
        self.return_rms.update(returns)
        return rewards / math.sqrt(float(self.return_rms.var) + 1e-8)

    def update(self, rollout: Rollout, rewards: np.ndarray) -> dict[str, float]:
        """GAE on ``rewards`` (T, K), then ``update_epochs`` of clipped-surrogate minibatch steps."""
        c = self.config
        if rewards.shape != rollout.env_rewards.shape:
            raise ValueError(f"rewards has shape {rewards.shape}, expected {rollout.env_rewards.shape}")
        if not np.all(np.isfinite(rewards)):
            raise FloatingPointError(f"non-finite rewards given to PPO.update at step {self.steps}")
        rewards = self._scale(np.asarray(rewards, dtype=np.float64), rollout.episode_end)
        obs = torch.from_numpy(rollout.obs.reshape(-1, rollout.obs.shape[-1]))
        with torch.no_grad():
            values = self.agent.value(obs).numpy().reshape(rewards.shape)
            next_values = self.agent.value(torch.from_numpy(rollout.next_obs)).numpy()
        adv, ret = gae(rewards, values, next_values, rollout.terminated, rollout.episode_end, c.gamma, c.gae_lambda)
        if c.anneal_lr:
            frac = max(0.0, 1.0 - (self.steps - rollout.num_transitions) / self.total_steps)
            self.optimizer.param_groups[0]["lr"] = frac * c.learning_rate
        b_act = torch.from_numpy(rollout.actions.reshape(-1, rollout.actions.shape[-1]))
        b_logp = torch.from_numpy(rollout.log_probs.reshape(-1))
        b_adv = torch.from_numpy(adv.reshape(-1)).float()
        b_ret = torch.from_numpy(ret.reshape(-1)).float()
        n = obs.shape[0]
        x_all = self.agent.normalize(obs)  # the statistics change only between rollouts
        whole = c.minibatch_size == n  # one full-batch step per epoch: no shuffle, the advantages normalised once
        if whole:
            b_adv = (b_adv - b_adv.mean()) / (b_adv.std() + 1e-8)
        for _ in range(c.update_epochs):
            perm = None if whole else torch.randperm(n, generator=self.generator)
            for start in range(0, n - c.minibatch_size + 1, c.minibatch_size):
                if whole:
                    x, act, logp, a, returns = x_all, b_act, b_logp, b_adv, b_ret
                else:
                    mb = perm[start:start + c.minibatch_size]
                    x, act, logp, a, returns = x_all[mb], b_act[mb], b_logp[mb], b_adv[mb], b_ret[mb]
                    a = (a - a.mean()) / (a.std() + 1e-8)
                ratio = (gaussian_log_prob(self.agent.actor(x), self.agent.log_std, act) - logp).exp()
                pg_loss = torch.max(-a * ratio, -a * ratio.clamp(1 - c.clip_coef, 1 + c.clip_coef)).mean()
                v_loss = 0.5 * (self.agent.critic(x).squeeze(-1) - returns).pow(2).mean()
                entropy = (self.agent.log_std + 0.5 + LOG_SQRT_2PI).sum()  # of a diagonal Gaussian
                loss = pg_loss + c.vf_coef * v_loss - c.ent_coef * entropy
                if not torch.isfinite(loss):
                    raise FloatingPointError(f"non-finite PPO loss at step {self.steps} "
                                             f"(pg {pg_loss.item()}, value {v_loss.item()})")
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(self.agent.parameters(), c.max_grad_norm)
                self.optimizer.step()
        self.agent.obs_rms.update(rollout.obs)  # statistics change only between rollouts
        return dict(pg_loss=pg_loss.item(), v_loss=v_loss.item(), entropy=entropy.item(),
                     clip_frac=float(((ratio - 1).abs() > c.clip_coef).float().mean()),
                     lr=self.optimizer.param_groups[0]["lr"], std=float(self.agent.log_std.detach().exp().mean()))

    def log_prob_of(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """log π(a|s) under the current policy (AIRL's discriminator needs it)."""
        with torch.no_grad():
            return self.agent.log_prob(torch.as_tensor(obs), torch.as_tensor(actions)).numpy()

    def state_dict(self) -> dict:
        """Everything needed to resume: networks, normalisers, optimiser, RNGs, env state, counters."""
        return {
            "agent": self.agent.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "return_rms": self.return_rms.state_dict(),
            "discounted": torch.from_numpy(self._discounted.copy()),
            "generator": self.generator.get_state(),
            "envs": {k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v
                     for k, v in self.envs.get_state().items()},
            "obs": torch.from_numpy(self._obs.copy()),
            "episode": torch.from_numpy(self._episode.copy()),
            "steps": self.steps,
            "episodes": self.episodes,
        }

    def load_state_dict(self, state: dict) -> None:
        self.agent.load_state_dict(state["agent"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.return_rms.load_state_dict(state["return_rms"])
        self._discounted = state["discounted"].numpy().copy()
        self.generator.set_state(state["generator"])
        self.envs.set_state({k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in state["envs"].items()})
        self._obs = state["obs"].numpy().copy()
        self._episode = state["episode"].numpy().copy()
        self.steps, self.episodes = int(state["steps"]), int(state["episodes"])

