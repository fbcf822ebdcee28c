"""What a target agent imitates: how well a classifier tells the source expert's states from TA's, in descriptions
of the same behaviour.

An L-joint expert's reach can be described by where its fingertip goes (the common dims) or by how it moves
its first M joints (``VIEWS``, named for any pair of bodies), or as the run's own discriminator reads the states
(``DISCRIMINATOR``: shaped, selected, gated). :func:`imitated_views` scores a finished run's TA in each on
held-out episodes (the evaluation targets and the next 100: one half fits a classifier, the other tests it): 0.5
is indistinguishable from the expert, 1.0 told apart every time.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from ..core.seeds import torch_threads
from ..core.storage import CorruptFileError, read_json, write_json
from ..imitation.ail import Discriminator
from ..imitation.methods import Normalizer, mlp
from ..learn.evaluate import Policy, rollout
from ..learn.experts import load_expert
from ..learn.ppo import policy_fn
from ..pipeline.cache import move_aside, run_lock
from ..pipeline.runs import expert_config, get_expert, imitation_discriminator, imitation_policies, source_expert_dir
from ..sim.envs import StateLayout

VIEWS: dict[str, Callable[[StateLayout, int], np.ndarray]] = {
    "fingertip and target": lambda layout, m: layout.common,
    "joints 1..M and target": lambda layout, m: layout.first_joints(m),
}
"""A description of the state in any body: (its layout, TA's number of joints M) to the dims it reads."""
STEPS = 300
"""Full-batch Adam steps of the classifier (step size 1e-2)."""
EPISODES = 200
"""Held-out episodes per policy: the evaluation targets and the next 100 (one half fits, the other tests)."""
EVERY = 5
"""Every how many steps of an episode a state is kept (consecutive states say much the same)."""
THREADS = 1
"""torch threads of every measurement here (rollouts and classifiers), whatever the caller's: its result is then the
same in any process on any machine."""


def held_out_accuracy(a: np.ndarray, b: np.ndarray, classifier: Callable[[int], torch.nn.Module],
                      seed: int = 0) -> np.ndarray:
    """Held-out accuracy of a classifier telling states ``a`` from ``b``, each (T, K, D) over K episodes: fitted on
    the first half of the episodes of each, tested on the second half. ``classifier(D)`` maps (B, D) standardised
    states to (B, C) logits; one accuracy per logit."""
    half = min(a.shape[1], b.shape[1]) // 2
    if half < 1:
        raise ValueError(f"separability needs at least 2 episodes of each, got {a.shape[1]} and {b.shape[1]}")

    def split(x: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        t = torch.as_tensor(x, dtype=torch.float32)
        return t[:, :half].reshape(-1, x.shape[-1]), t[:, half:2 * half].reshape(-1, x.shape[-1])

    (fit_a, test_a), (fit_b, test_b) = split(a), split(b)
    x_fit = torch.cat([fit_a, fit_b])
    y_fit = torch.cat([torch.zeros(len(fit_a)), torch.ones(len(fit_b))])[:, None]
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        norm, net = Normalizer(x_fit.shape[1], x_fit.numpy()), classifier(x_fit.shape[1])
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(STEPS):
        logits = net(norm(x_fit))
        loss = F.binary_cross_entropy_with_logits(logits, y_fit.expand_as(logits))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        right = (net(norm(test_a)) < 0).sum(0) + (net(norm(test_b)) > 0).sum(0)
    return right.numpy() / (len(test_a) + len(test_b))


def separability(a: np.ndarray, b: np.ndarray, seed: int = 0) -> float:
    """Held-out accuracy (:func:`held_out_accuracy`) of a classifier of two FC layers of 64 on every dim at once."""
    return float(held_out_accuracy(a, b, lambda dim: mlp(dim, 64, 1), seed)[0])


def held_out_states(policy: Policy, joints: int, episodes: int = EPISODES) -> np.ndarray:
    """A policy's states on the held-out episodes, every ``EVERY``-th step: (50 / EVERY, episodes, 3N + 6)."""
    return rollout(policy, joints, episodes)[1][EVERY - 1::EVERY]


def views(source: np.ndarray, expert_joints: int, target: np.ndarray, agent_joints: int) -> dict[str, float]:
    """The separability, in each of ``VIEWS``, of an L-joint body's states from an M-joint body's
    (``held_out_states``)."""
    L, M = StateLayout(expert_joints), StateLayout(agent_joints)
    return {name: separability(source[..., dims(L, M.num_joints)], target[..., dims(M, M.num_joints)])
            for name, dims in VIEWS.items()}


DISCRIMINATOR = "what its discriminator reads"
"""The third view of a run: the dims its discriminator's f_η reads, TA's states prepared as the run's extractor
prepares them (shaped, selected, gated); only for an extractor shared by every agent."""


def discriminator_view(disc: Discriminator, source: np.ndarray, target: np.ndarray) -> float:
    """The separability of SE's states from TA's as the run's discriminator reads them (NaN for separate extractors)."""
    x = disc.extractor
    if not x.shared:
        return float("nan")
    episode = np.broadcast_to(np.arange(target.shape[1]), target.shape[:2])
    with torch.no_grad():
        seen = [x.select(x.prepare(states, agent, episode if agent == "ta" else None), agent)[..., x.kept()]
                for states, agent in ((source, "se"), (target, "ta"))]
    return separability(*(np.asarray(v, dtype=np.float32) for v in seen))


def stored_views(path: Path, settings: dict) -> dict[str, float] | None:
    """A run's views kept by :func:`imitated_views`, or None where there are none measured with ``settings``; a damaged
    file raises CorruptFileError."""
    if not path.exists():
        return None
    stored = read_json(path)
    names = [*VIEWS, DISCRIMINATOR]
    if not (isinstance(stored, dict) and isinstance(stored.get("views"), dict)
            and list(stored["views"]) == sorted(names) and all(isinstance(v, float) for v in stored["views"].values())):
        raise CorruptFileError(f"{path} does not hold a run's separability in {names}")
    return {n: stored["views"][n] for n in names} if stored.get("settings") == settings else None


@torch_threads(THREADS)
def imitated_views(run_folders: list[str | Path], episodes: int = EPISODES) -> list[dict[str, float]]:
    """Each finished imitation run's TA against its source expert: ``views`` and ``DISCRIMINATOR``; an expert's
    states are rolled out once. Each run's are kept in its folder (``views-<episodes>.json``, with the settings
    they were measured with) and reused while those hold; a damaged file is moved aside and measured again."""
    settings = {"episodes": episodes, "every": EVERY, "steps": STEPS, "threads": THREADS}
    experts: dict[Path, np.ndarray] = {}
    seen = []
    for run in map(Path, run_folders):
        path = run / f"views-{episodes}.json"
        with run_lock(run):
            try:
                stored = stored_views(path, settings)
            except CorruptFileError as err:
                move_aside(path, str(err), then="measuring again")
                stored = None
            if stored is None:
                expert, ta, config = imitation_policies(run)
                L, M, folder = int(config["expert_joints"]), int(config["agent_joints"]), source_expert_dir(run)
                if folder not in experts:
                    experts[folder] = held_out_states(policy_fn(expert), L, episodes)
                target = held_out_states(policy_fn(ta), M, episodes)
                stored = {**views(experts[folder], L, target, M),
                          DISCRIMINATOR: discriminator_view(imitation_discriminator(run), experts[folder], target)}
                write_json(path, {"settings": settings, "views": stored})
        seen.append(stored)
    return seen


@torch_threads(THREADS)
def expert_views(expert_joints: int, agent_joints: int, budget: str, results: str | Path | None = None,
                 episodes: int = EPISODES) -> dict[str, float]:
    """The M-joint expert, trained on the true reward, against the L-joint one (``views``): where a TA that
    reaches as an expert of its own body does would sit."""
    L, M = (held_out_states(policy_fn(load_expert(get_expert(expert_config(j, 0, budget), results)[0])), j, episodes)
            for j in (expert_joints, agent_joints))
    return views(L, expert_joints, M, agent_joints)
