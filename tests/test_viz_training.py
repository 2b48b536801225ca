"""Training recordings (scalars, attention bars, embedding maps, sampled episodes) and the numpy t-SNE."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import imagine_phys  # noqa: F401  (registers the envs)
from imagine_phys.experiments.tsne import tsne
from imagine_phys.viz.readback import read_columns, verify
from imagine_phys.viz.sources import meta_from_playground
from imagine_phys.viz.training import TrainingRecorder, flatten_metrics, goal_groups, metric_entity


def test_metric_entities() -> None:
    flat = flatten_metrics({"sr": {"train": 0.5, "type_1": 0.25}, "loss/critic": 1.0, "note": "text", "x": True})
    assert flat == {"sr/train": 0.5, "sr/type_1": 0.25, "loss/critic": 1.0}
    assert metric_entity("sr/type_1") == "train/sr/type_1"
    assert metric_entity("goals/known train") == "train/goals/known\\ train"
    assert metric_entity("epoch_seconds") == "train/other/epoch_seconds"


def test_goal_groups() -> None:
    assert goal_groups("Grasp red cat") == {"predicate": "Grasp", "color": "red", "category": "animal"}
    assert goal_groups("Grow any living_thing") == {"predicate": "Grow", "color": "no color",
                                                    "category": "living_thing"}
    assert goal_groups("Grasp any blue thing")["category"] == "thing"
    assert goal_groups("Go top left") == {"predicate": "Go", "color": "no color", "category": "zone"}


def test_tsne_separates_clusters_and_is_seeded() -> None:
    rng = np.random.default_rng(0)
    centres = rng.normal(0.0, 6.0, size=(3, 20))
    x = np.concatenate([c + rng.normal(0.0, 1.0, size=(20, 20)) for c in centres])
    labels = np.repeat(np.arange(3), 20)
    y = tsne(x, perplexity=8, iterations=300, seed=1)
    assert y.shape == (60, 2) and np.array_equal(y, tsne(x, perplexity=8, iterations=300, seed=1))
    d = np.linalg.norm(y[:, None] - y[None], axis=2)
    np.fill_diagonal(d, np.inf)
    neighbours = np.argsort(d, axis=1)[:, :5]
    assert (labels[neighbours] == labels[:, None]).mean() > 0.95


@pytest.fixture(scope="module")
def training_recording(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("train") / "train.rrd"
    env = gym.make("ImaginePhys/PlaygroundKinematic-v0")
    rng = np.random.default_rng(0)
    goals = ["Grasp red cat", "Grow any plant", "Go top", "Grasp any blue thing", "Grow green dog", "Go left"]
    with TrainingRecorder(path, every=2) as recorder:
        for epoch in range(1, 5):  # epochs completed, as the trainer counts them
            recorder.log_epoch(epoch, {"sr": {"train": (epoch - 1) / 4, "type_5": 0.1},
                                       "loss": {"critic": 1.0 / epoch}, "goals": {"known": 10 * epoch}},
                               episodes=600 * epoch)
            recorder.log_attention(epoch, "Grasp red cat", np.linspace(0, 1, 84), kind="alpha")
            recorder.log_attention(epoch, "Grasp red cat", np.linspace(1, 0, 84), kind="beta")
            if recorder.should_record(epoch):
                obs, info = env.reset(seed=epoch, options={"goal": "Grow any plant"})
                meta = meta_from_playground(env.unwrapped.playground)
                observations, rewards = [obs], []
                for _ in range(50):
                    obs, reward, _, _, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
                    observations.append(obs)
                    rewards.append(reward)
                recorder.log_episode(epoch, meta, np.stack(observations), rewards=np.array(rewards),
                                     descriptions=info["descriptions"])
        points = recorder.log_embeddings(3, goals, rng.normal(size=(len(goals), 100)))
    env.close()
    return path, points, goals, read_columns(path)


def test_training_file_verifies(training_recording) -> None:
    path, *_ = training_recording
    assert verify(path).returncode == 0


def test_scalars_per_epoch(training_recording) -> None:
    _, _, _, cols = training_recording
    sr = cols["train/sr/train"]["Scalars:scalars"]
    assert sorted(sr.times["epoch"]) == [1, 2, 3, 4]
    assert [v[0] for v in sr.sorted_by("epoch")] == [0.0, 0.25, 0.5, 0.75]
    assert sorted(sr.times["episodes"]) == [600, 1200, 1800, 2400]
    assert len(cols["train/loss/critic"]["Scalars:scalars"]) == 4
    assert len(cols["train/goals/known"]["Scalars:scalars"]) == 4


def test_attention_bars(training_recording) -> None:
    _, _, _, cols = training_recording
    alpha = cols["attention/alpha/Grasp\\ red\\ cat"]["BarChart:values"]
    beta = cols["attention/beta/Grasp\\ red\\ cat"]["BarChart:values"]
    assert len(alpha) == 4 and len(beta) == 4
    tensor = alpha.sorted_by("epoch")[0][0]
    assert tensor["shape"] == [84]
    np.testing.assert_allclose(tensor["buffer"], np.linspace(0, 1, 84))
    np.testing.assert_allclose(beta.sorted_by("epoch")[-1][0]["buffer"], np.linspace(1, 0, 84))


def test_embedding_maps(training_recording) -> None:
    _, points, goals, cols = training_recording
    for field in ("predicate", "color", "category"):
        col = cols[f"embeddings/by_{field}/goals"]
        assert col["Points2D:labels"].values[0] == goals
        np.testing.assert_allclose(col["Points2D:positions"].values[0], points, atol=1e-6)
        assert cols[f"embeddings/by_{field}"]["AnnotationContext:context"].static
    predicate_ids = cols["embeddings/by_predicate/goals"]["Points2D:class_ids"].values[0]
    assert predicate_ids == [1, 2, 0, 1, 2, 0]  # Go, Grasp, Grow in the vocabulary's order


def test_sampled_episodes_on_the_epoch_timeline(training_recording) -> None:
    _, _, _, cols = training_recording
    agent = cols["world/agent"]["Points2D:positions"]
    assert len(agent) == 3 * 51
    assert sorted(set(agent.times["epoch"])) == [1, 2, 4]  # the first epoch, then every second
    texts = [t[0] for t in cols["episode/descriptions"]["TextDocument:text"].values]
    assert sum("in progress" not in t for t in texts) == 3


def test_rejects_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        TrainingRecorder(tmp_path / "bad.rrd", every=0)
    with TrainingRecorder(tmp_path / "ok.rrd") as recorder:
        with pytest.raises(ValueError):
            recorder.log_attention(0, "Go top", np.ones(84), kind="gamma")
        with pytest.raises(ValueError):
            recorder.log_embeddings(0, ["Go top"], points=np.zeros((2, 2)))


def test_training_loop_row_names() -> None:
    assert metric_entity("sr_test") == "train/sr/test"
    assert metric_entity("sr_type_5") == "train/sr/type_5"
    assert metric_entity("ic_extra") == "train/interactions/extra"
    assert metric_entity("critic_loss") == "train/loss/critic"
    assert metric_entity("reward_f1") == "train/reward_f1/f1"
    assert metric_entity("known_train") == "train/goals/known_train"
    assert metric_entity("imagination_coverage") == "train/goals/imagination_coverage"
    assert metric_entity("episodes_per_hour") == "train/other/episodes_per_hour"


class FakeTrainer:
    """The members of a Trainer that the epoch callback uses, with tiny deterministic networks."""

    def __init__(self) -> None:
        import torch

        from imagine_phys.reward.models import RewardModel, RewardModelConfig

        self.epoch, self.episodes = 0, 0
        self.reward_model = RewardModel(RewardModelConfig(seed=0, or_kind="max"))
        self.learner = type("Learner", (), {})()
        gate = torch.nn.Linear(100, 84)
        self.learner.actor = type("Actor", (), {"attention": lambda self, emb: torch.sigmoid(gate(emb))})()
        self.goals = type("Goals", (), {"known": ("Go top", "Go left", "Grasp red cat", "Grow any plant",
                                                   "Grasp any blue thing"), "imagined": ("Grow red cat",)})()
        self.config = type("Config", (), {"loop": type("Loop", (), {"backend": "kinematic"})()})()

    def embed(self, goals):
        return self.reward_model.encode(list(goals))

    def policy(self, obs, goals):
        return np.tile([0.5, 0.5, -1.0], (len(obs), 1))


def test_epoch_callback_logs_metrics_attention_embeddings_and_episodes(tmp_path: Path) -> None:
    from imagine_phys.viz.trainer_hooks import epoch_callback

    trainer = FakeTrainer()
    path = tmp_path / "hook.rrd"
    with TrainingRecorder(path, every=2) as recorder:
        hook = epoch_callback(recorder, attention_goals=("Grasp red cat", "Go top"), episode_goals=("Go top right",))
        for epoch in (1, 2, 3):
            trainer.epoch, trainer.episodes = epoch, 240 * epoch
            hook(trainer, {"epoch": epoch, "episodes": 240 * epoch, "sr_test": 0.1 * epoch, "critic_loss": 2.0})
    cols = read_columns(path)
    assert sorted(cols["train/sr/test"]["Scalars:scalars"].times["epoch"]) == [1, 2, 3]
    assert "train/other/epoch" not in cols
    alpha = cols["attention/alpha/Grasp\\ red\\ cat"]["BarChart:values"]
    assert sorted(alpha.times["epoch"]) == [1, 2] and alpha.values[0][0]["shape"] == [84]
    assert len(cols["attention/beta/Go\\ top"]["BarChart:values"]) == 2
    assert len(cols["embeddings/by_color/goals"]["Points2D:labels"].values[0]) == 6
    agent = cols["world/agent"]["Points2D:positions"]
    assert 2 < len(agent) <= 2 * 51 and set(agent.times["epoch"]) == {1, 2}  # rows while it moves (to the wall)
    assert max(cols["reward/oracle"]["Scalars:scalars"].times["step"]) == 101  # two 51-state episodes, one timeline
    final = np.array(agent.sorted_by("step")[-1][0])
    assert (final > 1.0).all()  # the constant policy walked to the top right corner
    texts = [t[0] for t in cols["episode/descriptions"]["TextDocument:text"].values]
    assert any("Go top right" in t for t in texts)
