"""All randomness of a run from one ``numpy.random.SeedSequence(seed)``, spawned into named streams.

An imitation run's streams (``IMITATION_STREAMS``, in this order):

* ``envs``: initial arm states and reach targets of SA's and TA's envs. One stream for both agents,
  so env k of SA and TA see the same targets: their rollouts pair up in time (CCA, autoencoders).
* ``sa``, ``ta``: each agent's network initialisation, action noise and minibatch order (PPO splits
  its stream into the initialisation and the rest).
* ``discriminator``: the initialisation of the discriminator's networks (extractor, head, aligner).
* ``minibatches``: the discriminator's and the autoencoders' minibatch draws.
* ``shaping``: state shaping's random slots and values.
* ``gate``: the noise of the learned gate (the ``gate`` extractor).

Names are appended, never inserted: ``SeedSequence.spawn`` numbers its children, so an appended name
leaves every earlier stream's seed as it was.
An expert run has ``envs`` and ``policy``. Evaluations never draw from a run's streams: their
episodes use fixed env seeds (``evaluate.EVAL_SEED``, ``SELECT_SEED``, ``experts.DEMO_SEED``).
The names and their order are part of every result: changing them changes results, so bump
``cache.RESULTS_SCHEMA`` with them.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch

IMITATION_STREAMS = ("envs", "sa", "ta", "discriminator", "minibatches", "shaping", "gate")
EXPERT_STREAMS = ("envs", "policy")


def streams(seed: int, names: tuple[str, ...]) -> dict[str, int]:
    """One 32-bit seed per name, from ``SeedSequence(seed).spawn(len(names))`` in the order given."""
    children = np.random.SeedSequence(seed).spawn(len(names))
    return {name: int(child.generate_state(1)[0]) for name, child in zip(names, children)}


@contextmanager
def torch_seeded(seed: int) -> Iterator[None]:
    """Run the block with torch's global generator seeded (network initialisation), restoring it after."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block (or, as a decorator, the function) on ``n`` torch threads, restoring the caller's after: a
    measurement's result then does not depend on how many threads the process calling it happens to use."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)
