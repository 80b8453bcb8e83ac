"""AMPPPO inside rsl-rl's OnPolicyRunner on a small synthetic VecEnv with exact control."""

import math

import pytest
import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import resolve_callable
from tensordict import TensorDict

from quadgen.stages.config import ConfigError
from quadgen.data.formats import read_clip
from quadgen.rl.amp_ppo import AMPPPO
from quadgen.rl.config import AMP_PPO_CLASS, rl_train_config, rsl_rl_train_cfg
from quadgen.rl.export import deterministic_actions
from quadgen.rl.motion_library import MotionLibrary
from quadgen.rl.runner import MemoryLogWriter, latest_checkpoint, list_checkpoints, make_runner, train

AMP_DIM, POLICY_DIM, CRITIC_DIM = 43, 48, 51


class SyntheticAMPEnv(VecEnv):
    """The env contract of quadgen.sim.env.LocomotionEnv, with a known AMP trajectory.

    AMP observation of env i after k steps of its episode: ``offset_i + 0.1 k`` in every
    dimension, so every true transition has ``s' = s + 0.1``; a reset sets it back to
    ``offset_i``. Env 0 terminates (not a time-out) after 3 steps, the others time out
    after ``max_episode_length`` steps. The reward is ``-mean(action^2)``.
    """

    def __init__(self, num_envs: int = 4, max_episode_length: int = 5, seed: int = 0) -> None:
        self.num_envs = num_envs
        self.num_actions = 12
        self.max_episode_length = max_episode_length
        self.device = "cpu"
        self.cfg = {"name": "synthetic", "max_episode_length": max_episode_length}
        self.step_dt = 0.02
        self.style_weight = 0.8
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.offset = torch.linspace(-0.5, 0.5, num_envs).unsqueeze(-1)
        self.last_action = torch.zeros(num_envs, 12)
        self.steps = 0
        self.resets = 0

    def get_amp_observations(self) -> torch.Tensor:
        return self._amp()

    def _amp(self) -> torch.Tensor:
        return (self.offset + 0.1 * self.episode_length_buf.unsqueeze(-1).float()).expand(-1, AMP_DIM).clone()

    def get_observations(self) -> TensorDict:
        amp = self._amp()
        policy = torch.cat([amp[:, :36], self.last_action], dim=-1)
        critic = torch.cat([policy, amp[:, :3]], dim=-1)
        return TensorDict({"policy": policy, "critic": critic}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        self.steps += 1
        self.last_action = actions.clamp(-5, 5).clone()
        reward = -actions.square().mean(dim=-1)
        self.episode_length_buf += 1
        amp_next = self._amp()  # before resets
        terminated = torch.zeros(self.num_envs, dtype=torch.bool)
        terminated[0] = self.episode_length_buf[0] >= 3
        time_outs = (self.episode_length_buf >= self.max_episode_length) & ~terminated
        dones = terminated | time_outs
        self.resets += int(dones.sum())
        self.episode_length_buf[dones] = 0
        extras = {"time_outs": time_outs, "amp_obs_next": amp_next,
                  "log": {"/reward/task": reward.mean(), "resets": dones.float().mean()}}
        return self.get_observations(), reward, dones.long(), extras


def small_cfg(**overrides):
    values = {
        "policy": {"actor_hidden_dims": [32, 32], "critic_hidden_dims": [32, 32]},
        "ppo": {"num_steps_per_env": 8, "num_learning_epochs": 2, "num_mini_batches": 2},
        "amp": {"disc_hidden_dims": [64, 32], "replay_capacity": 1000, "batch_size": 16},
        "max_iterations": 3, "save_interval": 1, "keep_checkpoints": 2,
    }
    values.update(overrides)
    return rl_train_config(values)


@pytest.fixture(scope="module")
def expert(mocap_dir):
    return MotionLibrary([read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt")], policy_dt=0.02)


def test_class_name_resolves_to_amp_ppo():
    assert resolve_callable(AMP_PPO_CLASS) is AMPPPO
    train_cfg = rsl_rl_train_cfg(small_cfg())
    assert train_cfg["algorithm"]["class_name"] == AMP_PPO_CLASS
    assert train_cfg["obs_groups"] == {"actor": ["policy"], "critic": ["critic"]}
    assert train_cfg["num_steps_per_env"] == 8 and train_cfg["algorithm"]["num_learning_epochs"] == 2


def test_default_config_is_the_reference_recipe():
    cfg = rl_train_config()
    train_cfg = rsl_rl_train_cfg(cfg)
    alg = train_cfg["algorithm"]
    assert train_cfg["num_steps_per_env"] == 24
    assert (alg["num_learning_epochs"], alg["num_mini_batches"], alg["learning_rate"]) == (5, 4, 1e-3)
    assert (alg["schedule"], alg["desired_kl"], alg["clip_param"]) == ("adaptive", 0.01, 0.2)
    assert (alg["gamma"], alg["lam"], alg["entropy_coef"]) == (0.99, 0.95, 0.01)
    assert train_cfg["actor"]["hidden_dims"] == [512, 256, 128] == train_cfg["critic"]["hidden_dims"]
    assert train_cfg["actor"]["activation"] == "elu"
    assert alg["amp_cfg"]["disc_hidden_dims"] == [1024, 512]
    assert alg["amp_cfg"]["grad_penalty_weight"] == 10.0 and alg["amp_cfg"]["replay_iterations"] == 8
    with pytest.raises(ConfigError, match="unknown key 'rl.amp.gp'"):
        rl_train_config({"amp": {"gp": 5}})


def test_style_reward_is_added_before_ppo_stores_it(expert):
    env = SyntheticAMPEnv()
    runner = make_runner(env, expert, small_cfg(console="none"), log_dir=None)
    alg = runner.alg
    assert isinstance(alg, AMPPPO) and alg.env is env and alg.expert is expert
    obs = env.get_observations()
    with torch.inference_mode():
        s = env.get_amp_observations()
        actions = alg.act(obs)
        obs, rewards, dones, extras = env.step(actions)
        expected = rewards + 0.8 * alg.discriminator.style_reward(s, extras["amp_obs_next"])
        alg.process_env_step(obs, rewards, dones, extras)
        torch.testing.assert_close(alg.storage.rewards[0, :, 0], rewards)  # the style comes once per rollout
        assert len(alg.replay_buffer) == 0
        alg.compute_returns(obs)
    assert not bool(extras["time_outs"].any())  # so PPO added no bootstrap term
    torch.testing.assert_close(alg.storage.rewards[0, :, 0], expected)
    assert len(alg.replay_buffer) == env.num_envs
    torch.testing.assert_close(alg.replay_buffer.states[:4], s)
    torch.testing.assert_close(alg._amp_obs, env.get_amp_observations())


def test_train_save_resume(tmp_path, expert):
    cfg = small_cfg()
    env = SyntheticAMPEnv()
    writer = MemoryLogWriter()
    runner = make_runner(env, expert, cfg, log_dir=tmp_path, writer=writer)
    assert isinstance(runner, OnPolicyRunner)
    summary = train(runner, iterations=2)
    assert summary["iterations_done"] == 2 and runner.current_learning_iteration == 2

    # every transition in the replay buffer is a true one, episode ends included (pre-reset s')
    buf = runner.alg.replay_buffer
    assert len(buf) == 2 * 8 * env.num_envs and env.resets > 0
    torch.testing.assert_close(buf.next_states[: len(buf)], buf.states[: len(buf)] + 0.1)

    for tag in ("Loss/surrogate", "Loss/value", "Loss/amp_disc", "Loss/amp_grad_penalty", "Loss/amp_expert_d",
                "Loss/amp_policy_d", "Loss/amp_style_reward", "Loss/amp_disc_accuracy"):
        steps = [step for step, _ in writer.history[tag]]
        assert steps == [0, 1], tag
        assert all(math.isfinite(v) for _, v in writer.history[tag]), tag
    style = writer.last("Loss/amp_style_reward")
    assert 0.0 <= style <= 2.0
    assert "/reward/task" in writer.history  # the env's extras["log"] reach the writer

    # as many discriminator steps as PPO mini-batches: 2 iterations x 2 epochs x 2 mini-batches
    assert _disc_steps(runner) == 8

    assert [p.name for p in list_checkpoints(tmp_path)] == ["model_0.pt", "model_1.pt"]
    ckpt = torch.load(latest_checkpoint(tmp_path), weights_only=False)
    assert ckpt["iterations_done"] == 2 and ckpt["iter"] == 1
    assert {"discriminator_state_dict", "discriminator_optimizer_state_dict"} <= set(ckpt)
    assert not list(tmp_path.glob(".tmp-*"))

    # a fresh runner (other seed) restores discriminator, its normaliser and optimiser
    fresh = make_runner(SyntheticAMPEnv(), expert, small_cfg(seed=5, console="none"), log_dir=None)
    fresh.load(str(latest_checkpoint(tmp_path)))
    assert fresh.current_learning_iteration == 2
    saved_disc = runner.alg.discriminator.state_dict()
    for key, value in fresh.alg.discriminator.state_dict().items():
        torch.testing.assert_close(value, saved_disc[key], msg=key)
    assert int(fresh.alg.discriminator.normalizer.count) > 0
    assert fresh.alg.disc_optimizer.state_dict()["state"].keys() == runner.alg.disc_optimizer.state_dict()["state"].keys()

    # resume from the directory: the count continues at iteration 2 and only one iteration is done
    writer2 = MemoryLogWriter()
    resumed = make_runner(SyntheticAMPEnv(), expert, cfg, log_dir=tmp_path, writer=writer2)
    summary = train(resumed, iterations=3, resume_from=tmp_path)
    assert summary["resumed_from"].endswith("model_1.pt")
    assert summary["iterations_done"] == 3
    assert [step for step, _ in writer2.history["Loss/amp_disc"]] == [2]
    assert [p.name for p in list_checkpoints(tmp_path)] == ["model_1.pt", "model_2.pt"]  # pruned, last good kept
    assert torch.load(tmp_path / "model_2.pt", weights_only=False)["iterations_done"] == 3

    # the trained actor, as exported: the deterministic action through the observation normaliser
    obs = resumed.env.get_observations()
    with torch.no_grad():
        expected = resumed.get_inference_policy()(obs)
    torch.testing.assert_close(deterministic_actions(resumed, obs["policy"]), expected)

    # a finished run resumed again does nothing
    again = make_runner(SyntheticAMPEnv(), expert, cfg, log_dir=tmp_path, writer=MemoryLogWriter())
    assert train(again, iterations=3, resume_from=tmp_path)["iterations_done"] == 3
    assert [p.name for p in list_checkpoints(tmp_path)] == ["model_1.pt", "model_2.pt"]


def _disc_steps(runner) -> int:
    states = runner.alg.disc_optimizer.state_dict()["state"].values()
    return {int(state["step"]) for state in states}.pop()


def test_discriminator_steps_can_be_set(expert):
    cfg = small_cfg(console="none")
    cfg.amp.num_updates = 3
    runner = make_runner(SyntheticAMPEnv(), expert, cfg, log_dir=None)
    train(runner, iterations=1)
    assert _disc_steps(runner) == 3


def test_contract_errors(expert):
    class NoAMP(SyntheticAMPEnv):
        @property
        def get_amp_observations(self):
            raise AttributeError("not an AMP env")

    env = NoAMP()
    with pytest.raises(TypeError, match="get_amp_observations"):
        make_runner(env, expert, small_cfg(console="none"), log_dir=None)
    slow = SyntheticAMPEnv()
    slow.step_dt = 0.04
    with pytest.raises(ValueError, match="policy_dt=0.04"):
        make_runner(slow, expert, small_cfg(console="none"), log_dir=None)


def test_replay_buffer_holds_the_configured_iterations(expert):
    env = SyntheticAMPEnv(num_envs=6)
    runner = make_runner(env, expert, small_cfg(amp={"disc_hidden_dims": [8], "replay_iterations": 3}, console="none"),
                         log_dir=None)
    assert runner.alg.replay_buffer.capacity == 3 * 6 * 8  # iterations x robots x steps per robot
    train(runner, 5)
    # after 5 iterations it holds the newest 3: the oldest pairs were overwritten
    assert len(runner.alg.replay_buffer) == 3 * 6 * 8 and runner.alg.replay_buffer.total_inserted == 5 * 6 * 8
    fixed = make_runner(SyntheticAMPEnv(num_envs=6), expert, small_cfg(console="none"), log_dir=None)
    assert fixed.alg.replay_buffer.capacity == 1000  # an explicit capacity wins


@pytest.mark.parametrize("key", ["batch_size", "num_updates"])
def test_discriminator_batch_and_steps_are_validated(key):
    """0 discriminator pairs or steps would train no discriminator: refused with the key named (these
    checks once sat after a return and never ran)."""
    with pytest.raises(ConfigError, match=rf"{key} must be at least 1"):
        rl_train_config({"amp": {key: 0}})


def test_shared_recipe_steps_the_discriminator_in_every_ppo_mini_batch_step(tmp_path, expert):
    """AMP for hardware's recipe: the discriminator's groups (trunk and head weight decay) are part of
    PPO's Adam, follow its adaptive learning rate, and take one step of a mini-batch's size of pairs per
    PPO mini-batch; a checkpoint of it resumes."""
    cfg = small_cfg(amp={"disc_hidden_dims": [64, 32], "replay_capacity": 1000, "optimizer": "shared"},
                    console="none")
    env = SyntheticAMPEnv()
    writer = MemoryLogWriter()
    runner = make_runner(env, expert, cfg, log_dir=tmp_path, writer=writer)
    alg = runner.alg
    assert alg.disc_optimizer is None
    names = [g.get("name") for g in alg.optimizer.param_groups]
    assert names[1:] == ["disc_trunk", "disc_head"]
    assert [g["weight_decay"] for g in alg.optimizer.param_groups[1:]] == [1e-3, 1e-1]
    disc_params = {id(p) for p in alg.discriminator.parameters()}
    assert disc_params == {id(p) for g in alg.optimizer.param_groups[1:] for p in g["params"]}
    before = [p.detach().clone() for p in alg.discriminator.parameters()]
    seen = []
    original = alg._disc_loss
    alg._disc_loss = lambda n: (seen.append(n), original(n))[1]
    train(runner, iterations=2)
    # 2 iterations x 2 epochs x 2 mini-batches, each of 4 robots x 8 steps / 2 = 16 pairs
    assert seen == [16] * 8
    disc_state = [alg.optimizer.state[p] for p in alg.discriminator.parameters()]
    assert {int(st["step"]) for st in disc_state} == {8}
    assert any(not torch.equal(a, b) for a, b in zip(before, alg.discriminator.parameters()))
    # the adaptive schedule sets every group's rate, the discriminator's included
    assert {g["lr"] for g in alg.optimizer.param_groups} == {alg.learning_rate}
    for tag in ("Loss/amp_disc", "Loss/amp_expert_d", "Loss/amp_policy_d", "Loss/amp_grad_penalty",
                "Loss/amp_disc_accuracy", "Loss/amp_style_reward"):
        assert [step for step, _ in writer.history[tag]] == [0, 1], tag
    assert 0.0 <= writer.last("Loss/amp_disc_accuracy") <= 1.0
    ckpt = torch.load(latest_checkpoint(tmp_path), weights_only=False)
    assert "discriminator_optimizer_state_dict" not in ckpt
    resumed = make_runner(SyntheticAMPEnv(), expert, cfg, log_dir=tmp_path, writer=MemoryLogWriter())
    assert train(resumed, iterations=3, resume_from=tmp_path)["iterations_done"] == 3
    with pytest.raises(ConfigError, match="num_updates must be null with optimizer 'shared'"):
        rl_train_config({"amp": {"optimizer": "shared", "num_updates": 2}})
