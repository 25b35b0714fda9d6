"""The two update paths (``learner.update``): one pure step function (algorithms/step.py), run eagerly for the
committed trials' bits or compiled for new runs. Compiling takes 20-30 s a learner shape, so all but one of the
compiled tests are marked slow; the checks that need no compiler run in the default suite."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from harness_helpers import tiny_config

from algorithms import Transition, make_learner
from algorithms.config import LearnerConfig, Wiring
from algorithms.learner import Dims
from harness.run import compiled
from harness.run.group import run_group, run_trial
from harness.store import read_json

ROOT = Path(__file__).resolve().parents[1]
WIRINGS = {
    "maddpg": Wiring(True, True),
    "cd_maddpg": Wiring(True, True, "curiosity"),
    "ddpg": Wiring(True, False),
    "ddpg_single": Wiring(False, False),
    "maddpg_td_per": Wiring(True, True, "td"),
}
FLOAT32_TOLERANCE = 2e-2
"""The largest parameter difference between the paths after 100 float32 updates from the same state (measured on
an Intel Xeon AVX-512: 1.7e-6 for DDPG-Single, 6e-4 to 5e-3 for the others). After one update it is already up to
1e-5: inductor's fused kernels round differently, and where a gradient is near Adam's eps (1e-8) its normalised
step amplifies that rounding to a sizeable share of the learning rate; TD-error priorities then resample on it."""
FLOAT64_TOLERANCE = 1e-12
"""The same step in float64: where rounding is out of the way the two paths must agree (measured: 3e-15)."""


def _filled(name: str, update: str) -> object:
    """A learner of ``name``'s wiring whose replay holds 512 fixed transitions (no acting, so both paths see the
    same batches as long as their priorities agree)."""
    wiring = WIRINGS[name]
    dims = Dims(6, 10, 18, 1) if wiring.multi_agent else Dims(1, 18, 18, 6)
    config = LearnerConfig(warmup_steps=0, batch_size=64, buffer_size=4096, train_every=1, update=update)
    learner = make_learner(wiring, dims, config, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(512):
        obs = rng.normal(size=(dims.n_agents, dims.obs_dim)).astype(np.float32)
        state = rng.normal(size=dims.state_dim).astype(np.float32)
        action = rng.uniform(-1, 1, (dims.n_agents, dims.act_dim)).astype(np.float32)
        next_obs, next_state = rng.normal(size=obs.shape).astype(np.float32), state + np.float32(0.1) * state
        learner.store(Transition(obs, state, action, float(rng.normal()), next_obs, next_state, False))
    return learner


def _largest_difference(a, b) -> float:
    return max(
        (p - q).abs().max().item()
        for m in ("actor", "critic")
        for p, q in zip(getattr(a, m).parameters(), getattr(b, m).parameters())
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", list(WIRINGS))
def test_the_two_paths_compute_the_same_mathematics(name):
    """One step from the same state in float64 agrees to :data:`FLOAT64_TOLERANCE` (the same mathematics); 100
    float32 steps stay within :data:`FLOAT32_TOLERANCE`, and are not equal (no claim of equality is made)."""
    import functools

    from algorithms import step
    from algorithms.learner import _adam_state, compiled_step

    learner = _filled(name, "reference")
    batch = learner.buffer.sample(64, learner.rng, 0.4) if learner.priority else learner.buffer.sample(64, learner.rng)
    tensors = {k: v.double() if v.is_floating_point() else v for k, v in learner._tensors(batch).items()}
    nets = {n: [p.detach().double() for p in m.parameters()] for n, m in learner._stepped_modules().items()}
    fresh = {n: _adam_state(o, False) for n, o in learner._stepped_optimizers().items()}
    zeros = {n: step.AdamState([m.double() for m in s.exp_avg], [v.double() for v in s.exp_avg_sq], 0) for n, s in fresh.items()}
    eager = step.gradient_step(learner.spec, nets, zeros, tensors)[0]
    counted = {n: s._replace(step=torch.tensor(0.0, dtype=torch.float64)) for n, s in zeros.items()}
    fast = torch.compile(functools.partial(step.gradient_step, learner.spec), fullgraph=True, dynamic=False)(
        nets, counted, tensors
    )[0]
    assert max((a - b).abs().max().item() for n in eager for a, b in zip(eager[n], fast[n])) <= FLOAT64_TOLERANCE
    assert compiled_step(learner.spec) is compiled_step(learner.spec)  # compiled once per shape and process
    eager, fast = _filled(name, "reference"), _filled(name, "compiled")
    for _ in range(100):
        eager.update()
        fast.update()
    assert 0 < _largest_difference(eager, fast) <= FLOAT32_TOLERANCE


def test_a_compiled_seed_in_a_stack_equals_it_alone_and_resumed(tmp_path):
    """The one compiled test of the default suite (one learner shape, compiled once for the process): a seed trained
    in a stack of three equals it trained alone and it resumed after its first checkpoint, bit for bit."""
    from harness_helpers import assert_resumes_bit_identically
    from test_group import _same_trial

    config = tiny_config("learner.update=compiled", "train.episodes=8", "env.max_episode_steps=20", "train.checkpoint_every=4")
    assert run_group("ddpg_single", [2, 3, 5], config, [tmp_path / "stack" / f"seed_{s}" for s in (2, 3, 5)]) == dict.fromkeys(
        (2, 3, 5), "complete"
    )
    assert run_trial("ddpg_single", 3, config, tmp_path / "alone") == "complete"
    _same_trial(tmp_path / "stack" / "seed_3", tmp_path / "alone")
    meta = read_json(tmp_path / "alone" / "meta.json")
    assert meta["config"]["learner"]["update"] == "compiled" and meta["compiled"]["torch"] == torch.__version__
    assert set(meta["compiled"]) == {"torch", "compiler", "compiler_version", "torch_threads", "cpu_kind"}
    assert_resumes_bit_identically("ddpg_single", tmp_path / "resume", overrides=("learner.update=compiled",))


TRAIN_IN_A_PROCESS = """
import sys
from pathlib import Path
import harness.run.compiled as compiled
from harness_helpers import tiny_config
from harness.run.group import run_trial
compiled.CACHE_DIR = Path(sys.argv[3])
print(run_trial(sys.argv[1], 1, tiny_config("learner.update=compiled", "train.episodes=6"), Path(sys.argv[2])))
"""


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["cd_maddpg", "maddpg_td_per"])
def test_two_processes_with_a_cold_then_a_warm_cache_give_the_same_bits(algo, tmp_path):
    from test_group import _same_trial

    env = {**os.environ, "PYTHONPATH": f"{ROOT / 'tests'}{os.pathsep}{ROOT}"}
    for run in ("cold", "warm"):  # the first process fills the cache, the second loads from it
        command = [sys.executable, "-c", TRAIN_IN_A_PROCESS, algo, str(tmp_path / run), str(tmp_path / "cache")]
        done = subprocess.run(command, env=env, capture_output=True, text=True)
        assert done.returncode == 0 and done.stdout.strip().endswith("complete"), done.stderr[-2000:]
    assert any((tmp_path / "cache").iterdir())
    _same_trial(tmp_path / "cold", tmp_path / "warm")


def test_no_compiler_is_one_line_naming_what_is_missing_and_how_to_choose_reference(monkeypatch):
    monkeypatch.setenv("CXX", "no-such-compiler-xyz")
    with pytest.raises(
        ValueError, match=r"needs a C\+\+ compiler .* \(no-such-compiler-xyz\): install one .* learner.update = \"reference\""
    ):
        compiled.prepare(tiny_config("learner.update=compiled"))
    compiled.prepare(tiny_config())  # the reference path needs no compiler


def test_the_compile_cache_is_a_private_folder_never_a_link_or_open_to_others(tmp_path):
    folder = compiled.private_cache(tmp_path / "cache")
    assert folder.is_dir() and (folder.stat().st_mode & 0o777) == 0o700
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(ValueError, match="not a link"):
        compiled.private_cache(tmp_path / "link")
    folder.chmod(0o755)
    with pytest.raises(ValueError, match="yours and private"):
        compiled.private_cache(folder)


def test_the_update_key_is_part_of_the_identity_and_left_out_at_its_default():
    from harness.store import config_hash

    reference, fast = tiny_config(), tiny_config("learner.update=compiled")
    assert "update" not in reference.to_dict()["learner"] and fast.to_dict()["learner"]["update"] == "compiled"
    assert config_hash(reference.to_dict()) != config_hash(fast.to_dict())
    with pytest.raises(ValueError, match="LearnerConfig.update='jit': must be 'reference' or 'compiled'"):
        LearnerConfig(update="jit")


def test_an_outside_learner_asked_for_the_compiled_path_is_refused_in_one_line():
    from envs import UR5SuctionEnv
    from harness.run.agents import build_agent

    config = tiny_config("learner.update=compiled")
    env = UR5SuctionEnv(config.env)
    try:
        with pytest.raises(ValueError, match='trained with learner.update = "reference"'):
            build_agent("linear_model_learner:linear_model", env, config, 0)
        with pytest.raises(ValueError, match="sb3_td3: learner.update = 'compiled'"):
            build_agent("sb3_td3", env, config, 0)
        agent, _ = build_agent("random", env, config, 0)  # a reference learns nothing: it runs under either path
        assert agent.update() == {}
    finally:
        env.close()
