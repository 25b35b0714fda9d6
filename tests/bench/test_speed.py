"""Speed benchmarks (pytest-benchmark; `make bench`, never in `make test`).

Absolute times drift on shared machines, so every comparison that matters is a ratio against a reference
measured in the same run; `harness/bench.py` turns the JSON into medians, ratios and achieved GFLOP/s.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch
from torch.utils.flop_counter import FlopCounterMode

from algorithms import Dims, LearnerConfig, Transition, make_learner
from algorithms.buffers import PrioritizedReplayBuffer
from algorithms.learner import step_together
from algorithms.networks import StackedMLP
from envs import UR5SuctionEnv, forward_kinematics
from harness.cast import wiring

pytestmark = pytest.mark.bench
torch.set_num_threads(1)

MULTI, SINGLE = Dims(6, 25, 18, 1), Dims(1, 18, 18, 6)
LEARNERS = {"ddpg": MULTI, "ddpg_single": SINGLE, "maddpg": MULTI, "cd_maddpg": MULTI}


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_env_step(benchmark, mode):
    env = UR5SuctionEnv(control_mode=mode)
    env.reset(seed=0)
    action = np.zeros(6, np.float32)

    def step():
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()

    benchmark.group = "env step"
    benchmark(step)


def test_env_step_simulator_calls(benchmark):
    """Only the PyBullet calls a kinematic step makes (set the joints, update contacts, the tip's pose, the contact
    query): the floor under the step, so that the bench says how much of a step is the task's own numpy and Python."""
    env = UR5SuctionEnv()
    env.reset(seed=0)
    q = env.q.copy()

    def simulator_calls():
        env.robot.set_joint_positions(q)
        env.sim.update_contacts()
        env.robot.tip_pose()
        env.robot.in_collision("ground")

    benchmark.group = "env step"
    benchmark(simulator_calls)


@pytest.mark.parametrize("batch", [1, 64, 1024])
def test_forward_kinematics(benchmark, batch):
    q = np.random.default_rng(0).uniform(-3, 3, size=(batch, 6))
    benchmark.group = "batched FK"
    benchmark.extra_info["batch"] = batch
    benchmark(forward_kinematics, q)


@pytest.fixture(scope="module")
def full_buffer():
    capacity = 1 << 20
    buffer = PrioritizedReplayBuffer(capacity, 1, 4, 4, 1, alpha=0.6, eps=0.01)
    buffer.tree.update(np.arange(capacity), np.random.default_rng(0).random(capacity))
    buffer.size = capacity
    return buffer


def test_per_add(benchmark, full_buffer):
    t = Transition(np.zeros((1, 4), np.float32), np.zeros(4), np.zeros((1, 1)), 0.0, np.zeros((1, 4)), np.zeros(4), False)
    benchmark.group = "prioritized replay, capacity 2^20"
    benchmark(full_buffer.add, t)


def test_per_sample_256(benchmark, full_buffer):
    rng = np.random.default_rng(0)
    benchmark.group = "prioritized replay, capacity 2^20"
    benchmark(full_buffer.sample, 256, rng, 0.5)  # tree search, IS weights and the gather of the batch


def test_per_update_256(benchmark, full_buffer):
    rng = np.random.default_rng(0)
    benchmark.group = "prioritized replay, capacity 2^20"
    benchmark(lambda: full_buffer.update_priorities(rng.integers(0, 1 << 20, 256), rng.random(256)))


def _ready_learner(algo: str, config: LearnerConfig = LearnerConfig()):
    dims = LEARNERS[algo]
    learner = make_learner(wiring(algo), dims, config.replace(warmup_steps=0, buffer_size=4096), seed=0)
    rng = np.random.default_rng(0)
    for _ in range(2048):
        obs = rng.normal(size=(dims.n_agents, dims.obs_dim)).astype(np.float32)
        state = rng.normal(size=dims.state_dim).astype(np.float32)
        action = rng.uniform(-1, 1, (dims.n_agents, dims.act_dim)).astype(np.float32)
        learner.store(Transition(obs, state, action, 0.0, obs, state, False))
    return learner


@pytest.mark.parametrize("algo", list(LEARNERS))
def test_learner_update(benchmark, algo):
    learner = _ready_learner(algo)
    with FlopCounterMode(display=False) as counter:
        step_together([learner])
    benchmark.group = "one gradient step, default sizes"
    benchmark.extra_info["flops"] = counter.get_total_flops()
    benchmark(step_together, [learner])


def _loop_forward_backward(nets, x):
    out = torch.stack([net(x[m]) for m, net in enumerate(nets)])
    out.sum().backward()


@pytest.mark.parametrize("impl", ["stacked", "loop"])
def test_six_agent_critic_stacked_vs_loop(benchmark, impl):
    width, batch, n = LearnerConfig().hidden_sizes[0], LearnerConfig().batch_size, 6
    x = torch.randn(n, batch, 24)
    benchmark.group = "6-agent critic forward+backward"
    if impl == "stacked":
        net = StackedMLP(n, 24, (width, width), 1)
        benchmark(lambda: net(x).sum().backward())
    else:
        nets = [
            torch.nn.Sequential(
                torch.nn.Linear(24, width),
                torch.nn.ReLU(),
                torch.nn.Linear(width, width),
                torch.nn.ReLU(),
                torch.nn.Linear(width, 1),
            )
            for _ in range(n)
        ]
        benchmark(_loop_forward_backward, nets, x)


def test_matmul_peak(benchmark):
    a, b = torch.randn(512, 512), torch.randn(512, 512)
    benchmark.group = "reference: fp32 matmul 512^3"
    benchmark.extra_info["flops"] = 2 * 512**3
    benchmark(torch.mm, a, b)


# ------------------------------------------------------------------------------------------- end to end
# A short real trial of the quick profile: 100 episodes, updates from step 1000 on, one evaluation episode.
END_TO_END = [
    "train.episodes=100",
    "train.eval_every=100",
    "train.eval_episodes=1",
    "train.checkpoint_every=1000",
    "learner.warmup_steps=1000",
]


def _trial_meta(tmp_path, algo: str, seed: int = 0) -> dict:
    from harness.config import load_run_config
    from harness.run.group import run_trial
    from harness.store import read_json

    run_dir = tmp_path / algo / f"seed_{seed}"
    shutil.rmtree(run_dir, ignore_errors=True)  # every round trains afresh
    run_trial(algo, seed, load_run_config("quick", END_TO_END), run_dir)
    return read_json(run_dir / "meta.json")


@pytest.mark.parametrize("algo", list(LEARNERS))
def test_end_to_end_trial(benchmark, tmp_path, algo):
    """Env steps per second of a short real trial and where its wall time goes (updates, env, the rest)."""
    benchmark.group = "end to end: 100-episode quick trial"
    meta = benchmark.pedantic(_trial_meta, args=(tmp_path, algo), rounds=3)
    benchmark.extra_info.update(
        env_steps=meta["env_steps"],
        updates=meta["updates"],
        wall_time_s=meta["wall_time_s"],
        update_share=meta["update_time_s"] / meta["wall_time_s"],
        env_share=meta["env_time_s"] / meta["wall_time_s"],
        update_time_s=meta["update_time_s"],
    )


def _sweep_wall_time(tmp_path, jobs: int) -> float:
    import time

    from harness.config import load_run_config
    from harness.run.sweep import plan, run_sweep

    config = load_run_config("quick", END_TO_END)
    root = tmp_path / f"jobs_{jobs}"
    shutil.rmtree(root, ignore_errors=True)
    start = time.perf_counter()
    report = run_sweep(config, plan(config, ["maddpg"], [0, 1], root), jobs=jobs, show_progress=False)
    assert report.ok
    return time.perf_counter() - start


@pytest.mark.parametrize("jobs", [1, 2])
def test_two_trials_with_jobs(benchmark, tmp_path, jobs):
    """Two MADDPG trials run one after another (--jobs 1) or side by side (--jobs 2). The median of 3 rounds is a
    round with warm workers (loky reuses them), so worker start-up does not count against --jobs 2."""
    benchmark.group = "sweep of 2 trials: --jobs 1 vs 2"
    benchmark.pedantic(_sweep_wall_time, args=(tmp_path, jobs), rounds=3)


# ------------------------------------------------------------------------------------------- seed stacking
STACKS = [1, 2, 3, 5]


UPDATES = ["reference", "compiled"]


def _ready_group(algo: str, k: int, update: str = "reference") -> list:
    """K learners of one algorithm at the default sizes, seeds 0..K-1, each with its own full replay."""
    learners = []
    for seed in range(k):
        learner = _ready_learner(algo, LearnerConfig(update=update))
        learner.rng = np.random.default_rng(seed)
        learners.append(learner)
    return learners


@pytest.mark.parametrize("k", STACKS)
@pytest.mark.parametrize("algo", list(LEARNERS))
def test_stacked_gradient_step(benchmark, algo, k):
    """One gradient step of each of K seeds' learners (algorithms.learner.step_together, the reference path)."""
    learners = _ready_group(algo, k)
    with FlopCounterMode(display=False) as counter:
        step_together(learners)
    benchmark.group = f"stacked gradient step: {algo}"
    benchmark.extra_info.update(flops=counter.get_total_flops(), stack=k, algo=algo)
    benchmark(step_together, learners)


@pytest.mark.parametrize("update", UPDATES)
@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("algo", list(LEARNERS))
def test_update_path_step(benchmark, algo, k, update):
    """One gradient step of each of K seeds' learners on either update path (compiled and warmed up first)."""
    learners = _ready_group(algo, k, update)
    for _ in range(3):
        step_together(learners)
    benchmark.group = f"update path, gradient step: {algo}"
    benchmark.extra_info.update(stack=k, algo=algo, update=update)
    benchmark(step_together, learners)


# A short stacked group at the paper profile's schedule (one gradient step of 256 per 10 env steps): 30 episodes,
# updates from env step 500 on, evaluations cut to two targets.
STACKED_TRIAL = [
    "train.episodes=30",
    "train.eval_every=30",
    "train.eval_episodes=2",
    "train.checkpoint_every=1000",
    "learner.warmup_steps=500",
]


def _group_metas(tmp_path, algo: str, k: int, update: str = "reference") -> list[dict]:
    from harness.config import load_run_config
    from harness.run.group import run_group
    from harness.store import read_json

    folders = [tmp_path / algo / update / f"k{k}" / f"seed_{s}" for s in range(k)]
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
    run_group(algo, list(range(k)), load_run_config("paper", [*STACKED_TRIAL, f"learner.update={update}"]), folders)
    return [read_json(folder / "meta.json") for folder in folders]


@pytest.mark.parametrize("k", STACKS)
@pytest.mark.parametrize("algo", list(LEARNERS))
def test_stacked_trial(benchmark, tmp_path, algo, k):
    """Env steps per second of all K seeds of a short group, updates, evaluation and bookkeeping included; and the
    share of the group's wall time its gradient steps took (each seed's meta carries its share of each update)."""
    benchmark.group = f"stacked group at the paper schedule: {algo}"
    metas = benchmark.pedantic(_group_metas, args=(tmp_path, algo, k), rounds=1)
    benchmark.extra_info.update(
        env_steps=sum(m["env_steps"] for m in metas),
        update_share=sum(m["update_time_s"] for m in metas) / max(m["wall_time_s"] for m in metas),
        stack=k,
        algo=algo,
    )


@pytest.mark.parametrize("update", UPDATES)
@pytest.mark.parametrize("algo", list(LEARNERS))
def test_update_path_segment(benchmark, tmp_path, algo, update):
    """A measured `paper`-settings segment of a group of 3 seeds on either update path: env steps per second,
    everything included; the compiled path warmed up first by one untimed group (its one-time compile is not
    timed here)."""
    benchmark.group = f"update path, group of 3 at the paper schedule: {algo}"
    if update == "compiled":
        _group_metas(tmp_path / "warm", algo, 3, update)
    metas = benchmark.pedantic(_group_metas, args=(tmp_path, algo, 3, update), rounds=1)
    benchmark.extra_info.update(env_steps=sum(m["env_steps"] for m in metas), stack=3, algo=algo, update=update)


def test_env_step_in_a_batch_of_5(benchmark):
    """Five kinematic envs stepped one after another, as a group of five seeds steps them each tick."""
    envs = [UR5SuctionEnv() for _ in range(5)]
    for seed, env in enumerate(envs):
        env.reset(seed=seed)
    action = np.zeros(6, np.float32)

    def step_all():
        for env in envs:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    benchmark.group = "env step"
    benchmark.extra_info["envs"] = 5
    benchmark(step_all)
