"""Benchmarks (``xdim bench ...``): throughput measured side by side in one run, as ratios.

Timings are medians of several repeats; the machine is shared and noisy, so read the ratios.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from types import SimpleNamespace

import gymnasium as gym
import mujoco
import numpy as np

from .sim.envs import EPISODE_STEPS, FRAME_SKIP, BatchedReacherEnv, ReacherEnv, StateLayout
from .sim.families import FAMILIES, TaskFamily


def median_rates(fns: dict[str, Callable[[], int]], repeats: int = 5) -> dict[str, float]:
    """Median steps/s of each function, timed round-robin so that a noisy spell hits all of them alike."""
    rates: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            n = fn()
            rates[name].append(n / (time.perf_counter() - t0))
    return {name: statistics.median(r) for name, r in rates.items()}


def raw_mujoco_rate(num_joints: int, steps: int) -> Callable[[], int]:
    """A tight ``mj_step`` loop on one MjData: the physical limit of one core (no obs, no reward)."""
    model = ReacherEnv(num_joints).model
    data = mujoco.MjData(model)

    def run() -> int:
        for _ in range(steps):
            mujoco.mj_step(model, data, nstep=FRAME_SKIP)
        return steps
    return run


def single_env_rate(env: gym.Env, steps: int, seed: int = 0) -> Callable[[], int]:
    """Step a single gymnasium env with zero actions, resetting at the end of each episode."""
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    env.reset(seed=seed)

    def run() -> int:
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()
        return steps
    return run


def vector_env_rate(envs: gym.vector.VectorEnv, steps: int, seed: int = 0) -> Callable[[], int]:
    """Step a vector env (autoreset on) with zero actions; returns env-steps (steps × num_envs)."""
    actions = np.zeros(envs.action_space.shape, dtype=np.float32)
    envs.reset(seed=seed)

    def run() -> int:
        for _ in range(steps):
            envs.step(actions)
        return steps * envs.num_envs
    return run


ENV_TARGETS = {"reacher": ("≥ 2x", "≥ 1x")}
"""The targets of a family's ratios batched / SyncVectorEnv and single / gymnasium, where the project set them."""


def env_labels(family: TaskFamily, num_envs: int) -> tuple[str, str, str, str]:
    """A family's rows in ``bench envs``: gymnasium's single and SyncVectorEnv, ours single and batched."""
    return (f"gymnasium {family.reference}", f"gymnasium {family.reference} SyncVectorEnv({num_envs})",
            f"xdimlib {family.env_id.removeprefix('xdimlib/')}", f"xdimlib {family.batched}({num_envs})")


def bench_envs(num_envs: int = 64, num_joints: int = 2, steps: int = 20 * EPISODE_STEPS,
               repeats: int = 5, num_links: int = 3) -> dict[str, float]:
    """env-steps/s of raw MuJoCo (the reacher), then for each task family (``sim.families``) gymnasium's env
    (single and SyncVectorEnv) and ours (single, batched), then our batched reacher on 2 physics threads."""
    sizes = {"num_joints": num_joints, "num_links": num_links}
    fns = {"raw mj_step (1 core)": raw_mujoco_rate(num_joints, steps * 10)}
    for family in FAMILIES.values():
        size = sizes[family.size]
        reference, reference_vec, single, batched = env_labels(family, num_envs)
        fns[reference] = single_env_rate(gym.make(family.reference), steps * 10)
        fns[reference_vec] = vector_env_rate(
            gym.make_vec(family.reference, num_envs=num_envs, vectorization_mode="sync"), steps)
        fns[single] = single_env_rate(gym.make(family.env_id, **{family.size: size}), steps * 10)
        fns[batched] = vector_env_rate(family.make_batched(num_envs, size), steps)
    fns[f"xdimlib BatchedReacherEnv({num_envs}, 2 threads)"] = vector_env_rate(
        BatchedReacherEnv(num_envs, num_joints, num_threads=2), steps)
    return median_rates(fns, repeats)


def print_envs(rates: dict[str, float], num_envs: int) -> None:
    width = max(map(len, rates))
    for name, rate in rates.items():
        print(f"{name:<{width}}  {rate:>10,.0f} env-steps/s")
    ratios = []
    for family in FAMILIES.values():
        reference, reference_vec, single, batched = env_labels(family, num_envs)
        batched_target, single_target = ENV_TARGETS.get(family.name, (None, None))
        ratios += [(f"ratio batched / gymnasium {family.reference} SyncVectorEnv",
                    rates[batched] / rates[reference_vec], batched_target),
                   (f"ratio single / gymnasium {family.reference}", rates[single] / rates[reference], single_target)]
    ours = rates[f"xdimlib BatchedReacherEnv({num_envs})"]
    ratios += [("ratio batched / raw mj_step (reacher)", ours / rates["raw mj_step (1 core)"], "≥ 0.60x"),
               ("ratio batched 2 threads / 1 thread (reacher)",
                rates[f"xdimlib BatchedReacherEnv({num_envs}, 2 threads)"] / ours, None)]
    width = max(len(name) for name, _, _ in ratios) + 1
    for name, ratio, target in ratios:
        print(f"{name + ':':<{width}} {ratio:.2f}x" + (f"  (target {target})" if target else ""))


def sb3_rate(num_joints: int, steps: int) -> Callable[[], int]:
    """Stable-Baselines3's PPO (its defaults: 2048-step rollouts, 10 epochs of 64-sample minibatches) learning
    ``xdimlib/Reacher-v0`` in 8 DummyVecEnv envs, one torch thread: the reference implementation's rate."""
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.env_util import make_vec_env

    def run() -> int:
        envs = make_vec_env("xdimlib/Reacher-v0", n_envs=8, seed=0, env_kwargs={"num_joints": num_joints})
        without_log_folder(SB3PPO("MlpPolicy", envs, n_steps=256, seed=0, device="cpu")).learn(total_timesteps=steps)
        return steps
    return run


def without_log_folder(model):
    """A Stable-Baselines3 model whose logger writes nothing (left alone, every ``learn`` makes an empty
    ``SB3-<date>`` folder in the temporary directory)."""
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def bench_expert_vs_sb3(family: str = "swimmer", size: int = 3, steps: int = 1_000_000,
                        seeds: tuple[int, ...] = (0,)) -> list[dict[str, float | int | str]]:
    """Our expert trainer beside Stable-Baselines3's PPO on one body, at the same env steps, both scored on our
    held-out evaluation episodes (deterministic policies, ``evaluate``): one row per learner and seed.

    Ours: ``runs.expert_config``'s settings for the family, trained into a temporary folder (never the cache).
    Stable-Baselines3: RL Zoo's tuned PPO for Swimmer (γ = 0.9999, observations normalised by ``VecNormalize``,
    rewards not; SB3's other defaults: one env, 2048-step rollouts, 10 epochs of 64-sample minibatches, λ = 0.95),
    without the Zoo's ``TimeFeatureWrapper`` (of sb3-contrib): the observation stays the env's for both. One torch
    thread for both."""
    import dataclasses
    import tempfile

    import torch
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from .learn.evaluate import evaluate
    from .learn.experts import load_expert, train_expert
    from .learn.ppo import policy_fn
    from .pipeline.runs import expert_config

    task = FAMILIES[family]
    torch.set_num_threads(1)
    rows: list[dict[str, float | int | str]] = []
    for seed in seeds:
        config = dataclasses.replace(expert_config(size, seed, "default", family), total_steps=steps)
        with tempfile.TemporaryDirectory() as folder:
            t0 = time.perf_counter()
            final = train_expert(config, folder, progress=False)
            wall = time.perf_counter() - t0
            best = load_expert(folder)
        ours = evaluate(policy_fn(best), size, family=family)
        rows.append({"learner": "xdimlib PPO (expert settings)", "seed": seed, "steps": final["env_steps"],
                     "wall_s": wall, **ours.to_dict()})
        envs = VecNormalize(make_vec_env(task.env_id, n_envs=1, seed=seed, env_kwargs={task.size: size}),
                            norm_obs=True, norm_reward=False)
        model = without_log_folder(SB3PPO("MlpPolicy", envs, gamma=0.9999, seed=seed, device="cpu"))
        t0 = time.perf_counter()
        model.learn(total_timesteps=steps)
        wall = time.perf_counter() - t0
        envs.training = False
        theirs = evaluate(lambda obs: model.predict(envs.normalize_obs(obs), deterministic=True)[0], size,
                          family=family)
        rows.append({"learner": "Stable-Baselines3 PPO (RL Zoo's Swimmer settings)", "seed": seed,
                     "steps": int(model.num_timesteps), "wall_s": wall, **theirs.to_dict()})
    return rows


def print_expert_vs_sb3(rows: list[dict[str, float | int | str]]) -> None:
    outcome = "forward_distance" if "forward_distance" in rows[0] else "final_distance"
    for row in rows:
        print(f"{row['learner']:<50} seed {row['seed']}: return {row['ret']:8.2f} ± {row['ret_std']:.2f}, "
              f"{outcome.replace('_', ' ')} {row[outcome]:.3f}, {row['steps']:,} env steps in {row['wall_s']:.0f} s")
    ours = [r["ret"] for r in rows if str(r["learner"]).startswith("xdimlib")]
    theirs = [r["ret"] for r in rows if not str(r["learner"]).startswith("xdimlib")]
    print(f"median return: ours {statistics.median(ours):.2f}, Stable-Baselines3 {statistics.median(theirs):.2f} "
          f"(target: ours ≥ Stable-Baselines3's)")


def bench_ppo(num_joints: int = 2, steps: int = 320_000, repeats: int = 3, vs_sb3: bool = False) -> dict[str, float]:
    """End-to-end PPO training env-steps/s (collection + updates) of the imitation learners' and the experts'
    PPO settings, beside the raw simulator (and, with ``vs_sb3``, Stable-Baselines3's PPO), in one run."""
    import torch

    from .learn.experts import EXPERT_PPO
    from .learn.ppo import PPO, Agent, PPOConfig

    configs = {"imitation": PPOConfig(), "expert": EXPERT_PPO}
    shares: dict[str, list[float]] = {name: [] for name in configs}  # fraction of each run spent collecting
    update_flops: dict[str, list[float]] = {name: [] for name in configs}  # the updates' matrix FLOP/s

    def train(name: str) -> Callable[[], int]:
        config = configs[name]

        def run() -> int:
            ppo = PPO(BatchedReacherEnv(config.num_envs, num_joints), config, seed=len(shares[name]),
                      total_steps=steps)
            t_collect = t_update = 0.0
            while ppo.steps < steps:
                t0 = time.perf_counter()
                rollout = ppo.collect()
                t1 = time.perf_counter()
                ppo.update(rollout, rollout.env_rewards)
                t_collect, t_update = t_collect + t1 - t0, t_update + time.perf_counter() - t1
            shares[name].append(t_collect / (t_collect + t_update))
            update_flops[name].append(matrix_flops(ppo.agent) * ppo.steps * config.update_epochs / t_update)
            return ppo.steps
        return run

    num_envs = PPOConfig().num_envs
    rates: dict[str, float] = median_rates({
        "raw mj_step (1 core)": raw_mujoco_rate(num_joints, steps // 4),
        f"xdimlib BatchedReacherEnv({num_envs})": vector_env_rate(
            BatchedReacherEnv(num_envs, num_joints), steps // num_envs // 4),
        **{f"PPO training, {name} settings": train(name) for name in configs},
        **({"Stable-Baselines3 PPO (8 envs)": sb3_rate(num_joints, steps // 4)} if vs_sb3 else {}),
    }, repeats)
    out = {**rates, "torch threads": torch.get_num_threads(), "sgemm 1024² (1 core), FLOP/s": sgemm_rate(repeats)}
    layout = StateLayout(num_joints)
    for name, config in configs.items():
        out[f"share collect, {name}"] = statistics.median(shares[name])
        out[f"update, {name}, FLOP/s"] = statistics.median(update_flops[name])
        agent = Agent(layout.dim, num_joints, config.hidden)
        out[f"passes alone, {name}, FLOP/s"] = passes_rate(agent, config.minibatch_size, repeats * 5)
    return out


def passes_rate(agent, batch: int, repeats: int = 15) -> float:
    """Matrix FLOP/s of an update epoch's matrix and sigmoid passes alone: the forward and backward of the actor
    and the critic by hand, without autograd, the loss, the clipping or the optimiser (the update's ceiling here)."""
    import torch
    x = torch.randn(batch, agent.actor.layers[0].in_features)

    def epoch() -> int:
        for net in (agent.actor, agent.critic):
            (w1, b1), (w2, b2), (w3, b3) = ((layer.weight.detach(), layer.bias.detach()) for layer in net.layers)
            s1 = torch.addmm(b1, x, w1.t()).sigmoid_()
            s2 = torch.addmm(b2, s1, w2.t()).sigmoid_()
            grad = torch.addmm(b3, s2, w3.t())
            grad.t() @ s2
            grad = torch.ops.aten.sigmoid_backward(grad @ w3, s2)
            grad.t() @ s1
            grad = torch.ops.aten.sigmoid_backward(grad @ w2, s1)
            grad.t() @ x
        return 1
    return median_rates({"epoch": epoch}, repeats)["epoch"] * matrix_flops(agent) * batch


def matrix_flops(module) -> int:
    """The matrix FLOPs one transition costs a PPO update epoch: forward (2 per weight) and backward (4 per weight)
    through every linear layer of the actor and the critic."""
    from torch import nn
    return 6 * sum(m.in_features * m.out_features for m in module.modules() if isinstance(m, nn.Linear))


def sgemm_rate(repeats: int = 3, n: int = 1024) -> float:
    """One core's float32 matrix-multiply rate (FLOP/s): the median of ``repeats`` timings of an n × n product."""
    import torch
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        a, b = torch.randn(n, n), torch.randn(n, n)
        a @ b  # warm the kernels
        times = []
        for _ in range(max(repeats, 3)):
            t0 = time.perf_counter()
            a @ b
            times.append(time.perf_counter() - t0)
    finally:
        torch.set_num_threads(threads)
    return 2 * n ** 3 / statistics.median(times)


def print_ppo(rates: dict[str, float]) -> None:
    for name in [k for k in rates if not k.startswith(("share", "torch", "update", "sgemm", "passes"))]:
        print(f"{name:<34}  {rates[name]:>10,.0f} env-steps/s")
    from .core import numerics
    sgemm = rates["sgemm 1024² (1 core), FLOP/s"]
    print(f"code paths: {numerics.label()} (MKL branch {numerics.mkl_branch()})")
    print(f"one core's sgemm (1024², this run): {sgemm / 1e9:.1f} GFLOP/s")
    for name in [k.removeprefix("update, ").removesuffix(", FLOP/s") for k in rates if k.startswith("update, ")]:
        flops, alone = rates[f"update, {name}, FLOP/s"], rates[f"passes alone, {name}, FLOP/s"]
        print(f"{name} update: {flops / 1e9:.1f} GFLOP/s of matrix work = {flops / sgemm:.2f} of sgemm "
              f"(its matrix and sigmoid passes alone: {alone / sgemm:.2f} of sgemm)")
    print(f"torch threads {rates['torch threads']}")
    for name in [k.removeprefix("share collect, ") for k in rates if k.startswith("share collect, ")]:
        ppo = rates[f"PPO training, {name} settings"]
        sb3 = rates.get("Stable-Baselines3 PPO (8 envs)")
        print(f"{name} settings: {rates[f'share collect, {name}']:.0%} of the time collecting; "
              f"ratio to raw mj_step {ppo / rates['raw mj_step (1 core)']:.2f}"
              + (f"; to Stable-Baselines3's PPO {ppo / sb3:.1f}x (measured in this run)" if sb3 else ""))
    print("targets: the update ≥ 0.50 of sgemm and PPO end to end ≥ 0.50 of raw mj_step; an expert's 1.5M steps "
          "within 2 minutes (≥ 12.5k env-steps/s)")


def bench_ail(method: str = "airl+shaping", steps: int = 192_000, repeats: int = 3) -> dict[str, float]:
    """Env-steps/s of an imitation run (SA + TA + discriminator) beside plain PPO, measured in one run.

    Synthetic demonstrations (random states) stand in for an expert: throughput does not depend
    on what the demos contain.
    """
    from .imitation.ail import AILConfig, AILTrainer
    from .learn.ppo import PPO, PPOConfig

    config = AILConfig(method=method, steps=steps)
    sources = synthetic_sources(config.source_joints)

    agents = {"n": 1}

    def ail() -> int:
        trainer = AILTrainer(config, sources)
        agents["n"] = 2 if trainer.sa is not None else 1
        while trainer.steps < steps:
            trainer.iterate()
        return trainer.env_steps

    def ppo() -> int:
        learner = PPO(BatchedReacherEnv(PPOConfig().num_envs, config.agent_joints), PPOConfig(), 0, steps)
        while learner.steps < steps:
            rollout = learner.collect()
            learner.update(rollout, rollout.env_rewards)
        return learner.steps

    return {**median_rates({"ppo": ppo, "ail": ail}, repeats), "agents": agents["n"]}


def print_ail(rates: dict[str, float], method: str) -> None:
    agents = int(rates["agents"])
    who = "SA + TA + discriminator" if agents == 2 else "TA + discriminator"
    print(f"{'PPO, one agent':<40}  {rates['ppo']:>10,.0f} env-steps/s")
    print(f"{method + f' ({who})':<40}  {rates['ail']:>10,.0f} env-steps/s, all agents' steps; "
          f"{rates['ail'] / agents:,.0f} per agent")
    ratio = rates["ail"] / rates["ppo"]
    note = "; above 1 only by noise: run it alone" if ratio > 1 else ""
    print(f"per env step, imitation / PPO: {ratio:.2f} (the discriminator's cost {max(1 - ratio, 0):.0%}; target ≤ 30%"
          f"{note}); per agent: {ratio / agents:.2f} ({agents} agent(s) learning at once)")


def synthetic_sources(source_joints: tuple[int, ...], episodes: int = 100,
                      family: str = "reacher") -> dict[int, SimpleNamespace]:
    """Random states (their own next states) and actions in each source body's layout: throughput does not depend
    on what demos contain."""
    rng, sources, task = np.random.default_rng(0), {}, FAMILIES[family]
    for j in source_joints:
        layout = task.make_layout(j)
        obs = rng.normal(size=(episodes, task.episode_steps, layout.dim)).astype(np.float32)
        actions = rng.uniform(-1, 1, size=(episodes, task.episode_steps, layout.num_joints)).astype(np.float32)
        sources[j] = SimpleNamespace(obs=obs, next_obs=obs, actions=actions)
    return sources


def cluster_task(method: str, negatives: str, steps: int, seed: int) -> int:
    """One imitation run of ``steps`` on synthetic demos in a worker (one torch thread); its env steps."""
    import torch

    from .imitation.ail import AILConfig, AILTrainer

    torch.set_num_threads(1)
    config = AILConfig(method=method, negatives=negatives, steps=steps, seed=seed)
    trainer = AILTrainer(config, synthetic_sources(config.source_joints))
    while trainer.steps < steps:
        trainer.iterate()
    return trainer.env_steps


def bench_cluster(tasks: int = 8, steps: int = 32_000, repeats: int = 3, workers: tuple[int, ...] = (1, 2),
                  method: str = "gail+common", negatives: str = "ta") -> dict[int, float]:
    """Env-steps/s of one sweep of ``tasks`` imitation runs on a Dask ``LocalCluster`` of each worker count
    (single-threaded worker processes), the clusters started and warmed up first and their sweeps timed
    round-robin (median of ``repeats``): what the cluster adds on top of the runs, start-up aside."""
    from distributed import Client, LocalCluster

    clusters = {w: LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=":0")
                for w in workers}  # (":0": a free port each; with none, the second cluster warns that 8787 is taken)
    clients = {w: Client(c) for w, c in clusters.items()}
    try:
        for w, client in clients.items():  # imports and first-call costs, on every worker
            client.gather(client.map(cluster_task, [method] * w, [negatives] * w, [3200] * w, range(w), pure=False))

        def sweep(client: Client) -> Callable[[], int]:
            def run() -> int:
                futures = client.map(cluster_task, [method] * tasks, [negatives] * tasks, [steps] * tasks,
                                     range(tasks), pure=False)
                return sum(client.gather(futures))
            return run
        return median_rates({w: sweep(client) for w, client in clients.items()}, repeats)
    finally:
        for w in workers:
            clients[w].close()
            clusters[w].close()


def print_cluster(rates: dict[int, float]) -> None:
    for w, rate in rates.items():
        print(f"LocalCluster, {w} worker{'s' if w > 1 else ''}  {rate:>10,.0f} env-steps/s")
    if 1 in rates and 2 in rates:
        print(f"ratio 2 workers / 1 worker: {rates[2] / rates[1]:.2f}x  (target ≥ 1.8x; run it alone: the two "
              "workers need both cores)")
