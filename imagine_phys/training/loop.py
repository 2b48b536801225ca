"""The IMAGINE training loop (paper Algorithm 1) on a native vector Playground.

One *cycle*: draw a goal per arena (random embeddings while nothing is known; then known goals, or imagined ones
once imagination is on), organise each arena's scene for its goal, act for 50 steps with one batched actor call per
step, hear the social partner's train descriptions of the final states, store the episodes (indexed under every
goal they satisfy: said goals, plus imagined goals the learned reward judges reached), update the goal memory and
imagination, run ``updates_per_cycle`` HER-DDPG updates and one Polyak step. The reward function is retrained every
``reward_update_every`` episodes. An *epoch* of cycles ends with an evaluation, a metrics row and a checkpoint.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import torch

from grammar.imagination import GoalImaginer, coverage_precision
from grammar.split import TYPE_NAMES, make_split
from imagine_phys.agent.ddpg import act, ddpg_update, explore, make_learner, update_targets
from imagine_phys.agent.goals import GoalConfig, GoalMemory, GoalSampler
from imagine_phys.agent.her import GoalScorer, LearnedRewardScorer, relabel
from imagine_phys.agent.judgement_cache import JudgementCache
from imagine_phys.agent.replay import EpisodeReplay
from imagine_phys.envs.obs_oracle import ObservationOracle
from imagine_phys.reward.goal_judge import GoalJudge
from imagine_phys.reward.memory import RewardMemory
from imagine_phys.reward.models import RewardModel
from imagine_phys.reward.trainer import RewardTrainer, train_reward
from imagine_phys.training.config import NO_IMAGINATION, TrainConfig
from imagine_phys.training.evaluation import evaluate, make_vector_env
from imagine_phys.training.run_dir import RunDir

logger = logging.getLogger(__name__)
STEPS = 50


@dataclass(frozen=True)
class OracleScorer:
    """The social partner's rules judged on states (a ``GoalScorer``): the oracle reward of ablations."""

    oracle: ObservationOracle = field(default_factory=ObservationOracle)

    def all_pairs(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(self.oracle.all_pairs(states.cpu().numpy(), goals))

    def paired(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(self.oracle.paired(states.cpu().numpy(), goals))


@dataclass
class EpochStats:
    """Counters accumulated over one epoch's training episodes."""

    episodes: int = 0
    ic_train: int = 0
    ic_test: int = 0
    ic_extra: int = 0
    critic_loss: list[float] = field(default_factory=list)
    actor_loss: list[float] = field(default_factory=list)
    her_positive: list[float] = field(default_factory=list)
    reward_f1: float = float("nan")
    reward_updates: int = 0
    reward_fits: int = 0
    """Fits made by this epoch's reward updates: one per update, plus its restarts (``RewardTrainConfig.restarts``)."""
    reward_restarts_kept: int = 0
    """Reward updates whose kept fit was a restart (a fresh head; a fresh encoder too unless ``restart_encoder``)."""
    updates: int = 0
    update_seconds: float = 0.0
    collect_seconds: float = 0.0
    reward_seconds: float = 0.0


def make_imaginer(method: str, seed: int) -> Callable[[Sequence[str]], tuple[str, ...]] | None:
    """The grammar's goal imaginer as the goal memory's callable (None for ``none``)."""
    if method == NO_IMAGINATION:
        return None
    imaginer = GoalImaginer(method, seed=seed)
    return imaginer.update


class Trainer:
    """Owns every part of a run (env, networks, reward model, memories, generators) and runs Algorithm 1."""

    def __init__(self, config: TrainConfig, run_dir: RunDir | None = None) -> None:
        self.config, self.run_dir = config, run_dir
        loop = config.loop
        self.device = torch.device(loop.device)
        seeds = np.random.SeedSequence(loop.seed).spawn(4)
        self.rng = np.random.default_rng(seeds[0])  # exploration, replay sampling, relabelling
        self.env = make_vector_env(loop.backend, loop.episodes_per_cycle, autoreset_goals="random")
        self.env.reset(seed=int(seeds[1].generate_state(1)[0]))
        self.learner = make_learner(config.ddpg, seed=loop.seed)
        for module in (self.learner.actor, self.learner.critic, self.learner.actor_target, self.learner.critic_target):
            module.to(self.device)
        self.reward_model = RewardModel(replace(config.reward_model, seed=loop.seed)).to(self.device)
        self.reward_memory = RewardMemory(capacity=50_000)
        self.replay = EpisodeReplay(config.replay)
        self.judgements = (JudgementCache(config.replay.capacity_episodes, config.replay.steps)
                           if config.her.cache_judgements else None)
        onset = None if loop.imagination == NO_IMAGINATION else loop.imagination_from_epoch
        goal_config = GoalConfig(imagination_from_epoch=onset, imagined_probability=loop.imagined_goal_probability,
                                 episodes_per_epoch=loop.episodes_per_epoch)
        self.imaginer = make_imaginer(loop.imagination, loop.seed)
        self.goals = GoalMemory(goal_config, self.imaginer)
        self.sampler = GoalSampler(goal_config, seeds[2])
        self.oracle = OracleScorer()
        self.scorer: GoalScorer = self.oracle if loop.reward == "oracle" else LearnedRewardScorer(
            reward_fn=self.reward_model.prob_all, paired_fn=self.reward_model.prob, bf16=config.ddpg.bf16,
            by_name=GoalJudge(self.reward_model))
        self.episodes = 0
        self.epoch = 0
        self.last_reward_update = 0
        self.reward_updates = 0
        self.reward_trainer = (RewardTrainer(self.reward_model, config.reward_train)
                               if config.reward_train.keep_optimizer else None)
        self.stats = EpochStats()
        self.split = make_split()

    # ------------------------------------------------------------------ acting
    def embed(self, goals: Sequence[str]) -> torch.Tensor:
        """Current goal embeddings (cached until the encoder changes)."""
        return self.reward_model.encode(list(goals)).to(self.device)

    def policy(self, obs: np.ndarray, goals: list[str]) -> np.ndarray:
        """Greedy actions for (B, 240) states and goal strings (the evaluated policy)."""
        emb = self.embed(list(dict.fromkeys(goals)))
        index = {g: i for i, g in enumerate(dict.fromkeys(goals))}
        rows = emb[torch.as_tensor([index[g] for g in goals])]
        return act(self.learner.actor, obs, rows, self.config.ddpg.bf16)

    def collect_cycle(self) -> None:
        """One episode in each arena; stores them and updates the goal and reward memories."""
        loop, n = self.config.loop, self.config.loop.episodes_per_cycle
        start = time.perf_counter()
        draw = self.sampler.sample(self.goals, n, self.episodes)
        known_goal = np.array([g is not None for g in draw.goals])
        emb = torch.from_numpy(draw.random_embeddings).to(self.device)
        if known_goal.any():
            emb[torch.from_numpy(known_goal)] = self.embed([g for g in draw.goals if g is not None])
        obs, _ = self.env.reset(options={"organise_for": list(draw.goals)})
        greedy = self.rng.random() < loop.greedy_cycle_fraction
        obs_buf = np.empty((n, STEPS + 1, obs.shape[1]), dtype=np.float32)
        act_buf = np.empty((n, STEPS, 3), dtype=np.float32)
        info: dict[str, Any] = {}
        for t in range(STEPS):
            obs_buf[:, t] = obs
            action = act(self.learner.actor, obs, emb, self.config.ddpg.bf16)
            if not greedy:
                action = explore(action, self.rng, loop.noise_eps, loop.random_eps)
            act_buf[:, t] = action
            obs, _, _, _, info = self.env.step(action)
        if "final_obs" not in info:
            raise RuntimeError("the vector env did not end its episodes after 50 steps")
        final = info["final_obs"]
        obs_buf[:, STEPS] = final
        allowed = self.config.loop.predicates
        said = [[g for g in d["train"] if g.split(" ", 1)[0] in allowed] for d in info["descriptions"]]
        s = self.stats
        s.ic_train += sum(len(d["train"]) for d in info["descriptions"])
        s.ic_test += sum(len(d["test"]) for d in info["descriptions"])
        s.ic_extra += sum(len(d["extra"]) for d in info["descriptions"])
        for episode_said in said:
            self.goals.observe(episode_said, self.episodes)
        self.reward_memory.add(final, said)
        index_goals = [list(g) for g in said]
        tested = self._imagined_to_test()
        if tested:
            reached = self._judge(final, tested)
            for i in range(n):
                index_goals[i] += [tested[j] for j in np.flatnonzero(reached[i])]
        self.replay.add_episodes(obs_buf, act_buf, index_goals)
        self.episodes += n
        s.episodes += n
        new_imagined = self.goals.update_imagination(self.episodes)
        if new_imagined and loop.reindex_on_imagination:
            self._index_stored(new_imagined)
        s.collect_seconds += time.perf_counter() - start

    def _imagined_to_test(self) -> list[str]:
        """The imagined goals this cycle's episodes are tested against: all, or ``imagined_goals_per_episode`` drawn
        uniformly without replacement (one draw shared by the cycle's episodes, as the original's workers did)."""
        imagined = self.goals.imagined
        if not imagined or not self.goals.imagination_active(self.episodes):
            return []
        cap = self.config.loop.imagined_goals_per_episode
        if cap == 0 or len(imagined) <= cap:
            return list(imagined)
        return [imagined[int(j)] for j in np.sort(self.rng.choice(len(imagined), size=cap, replace=False))]

    def _judge(self, states: np.ndarray, goals: Sequence[str]) -> np.ndarray:
        """(B, G) bool: the agent's own judgement (learned or oracle reward) of states against goals."""
        tensor = torch.from_numpy(np.ascontiguousarray(states)).to(self.device)
        return self.scorer.all_pairs(tensor, list(goals), self.embed(goals)).cpu().numpy()

    def _index_stored(self, goals: Sequence[str]) -> None:
        """Index stored episodes under newly imagined goals their final state is judged to reach."""
        ids = self.replay.stored_episode_ids()
        for start in range(0, len(ids), 4096):
            chunk = ids[start:start + 4096]
            reached = self._judge(self.replay.final_obs(chunk), goals)
            self.replay.add_goals(chunk, [[goals[int(j)] for j in np.flatnonzero(row)] for row in reached])

    # ------------------------------------------------------------------ learning
    def update_policy(self) -> None:
        """``updates_per_cycle`` HER-DDPG updates, then one Polyak step of the targets."""
        loop, s = self.config.loop, self.stats
        if len(self.replay) == 0 or not self.goals.known:
            return
        if loop.policy_updates_wait_for_reward and self.reward_updates == 0:
            return
        start = time.perf_counter()
        imagined = self.goals.imagined if self.goals.imagination_active(self.episodes) else ()
        known = self.goals.known
        per_update = self._relabel_asks_per_update()
        asks_left = self._relabel_asks_left() if self.judgements is not None else 0.0
        for update in range(loop.updates_per_cycle):
            sample = self.replay.sample(loop.batch_size, self.rng)
            expected = (self.expected_asks(sample.episode_ids, asks_left - update * per_update)
                        if self.judgements is not None else None)
            batch, her_info = relabel(sample, self.replay.goal_names, scorer=self.scorer, embed=self.embed,
                                      known=known, imagined=imagined, rng=self.rng, config=self.config.her,
                                      cache=self.judgements, expected_asks=expected)
            batch = type(batch)(*(t.to(self.device) for t in batch))
            info = ddpg_update(self.learner, batch, self.config.ddpg)
            s.critic_loss.append(float(info.critic_loss))
            s.actor_loss.append(float(info.actor_loss))
            s.her_positive.append(float(her_info.positive.mean()))
        update_targets(self.learner, self.config.ddpg)
        s.updates += loop.updates_per_cycle
        s.update_seconds += time.perf_counter() - start

    def expected_asks(self, episode_ids: np.ndarray, asks_left: float) -> np.ndarray:
        """(n,) how often each sampled row's transition is expected to be asked for before the next reward update:
        this ask, plus its share of the ``asks_left`` candidate-scored rows still to come (the judgement cache's
        buying rule)."""
        share = self.replay.draw_probabilities(episode_ids) / self.config.replay.steps
        return 1.0 + share * asks_left

    def _relabel_asks_per_update(self) -> float:
        """Rows one update scores against candidates (every row, or the relabelled share)."""
        her, batch = self.config.her, self.config.loop.batch_size
        return float(batch if her.relabel_every_row else batch * her.relabel_ratio)

    def _relabel_asks_left(self) -> float:
        """Candidate-scored rows from this cycle's first update to the next reward update (which clears the
        judgement cache): the cycles left, this one included, times their updates."""
        loop = self.config.loop
        cycles = 1 + max(0, math.ceil((self.last_reward_update + self._reward_update_due() - self.episodes)
                                      / loop.episodes_per_cycle))
        return cycles * loop.updates_per_cycle * self._relabel_asks_per_update()

    def _reward_update_due(self) -> int:
        """Episodes between the last reward update (or the start) and the next one."""
        loop = self.config.loop
        return loop.reward_update_every if self.reward_updates else loop.first_reward_update_at

    def maybe_update_reward(self) -> None:
        """Retrain the reward function (and with it the language encoder) every ``reward_update_every`` episodes.

        With the oracle reward the learned reward still trains: it is what gives goal embeddings their meaning
        (an untrained LSTM maps every goal to nearly the same vector); only the rewards of RL come from the oracle.
        """
        if self.episodes - self.last_reward_update < self._reward_update_due():
            return
        known = self.goals.known
        if not known or len(self.reward_memory) == 0:
            return
        start = time.perf_counter()
        seed = self.config.loop.seed + self.episodes
        if self.reward_trainer is None:  # a fresh Adam for every update
            result = train_reward(self.reward_model, self.reward_memory, known,
                                  replace(self.config.reward_train, seed=seed))
        else:  # one Adam across updates (the original); the batches and split still reseeded per update
            self.reward_trainer.rng = np.random.default_rng(seed)
            result = self.reward_trainer.fit(self.reward_memory, known)
        self.last_reward_update = self.episodes
        self.reward_updates += 1
        if self.judgements is not None:  # judgements of the previous reward function
            self.judgements.clear()
        self.stats.reward_f1 = result.best_score
        self.stats.reward_updates += 1
        self.stats.reward_fits += len(result.fit_scores)
        self.stats.reward_restarts_kept += int(result.kept_fit > 0)
        self.stats.reward_seconds += time.perf_counter() - start

    # ------------------------------------------------------------------ epochs
    def train_epoch(self, progress: Callable[[int], None] | None = None) -> dict[str, Any]:
        """One epoch of cycles, then evaluation; returns the epoch's metrics row."""
        self.stats = EpochStats(reward_f1=self.stats.reward_f1)
        start = time.perf_counter()
        for _ in range(self.config.loop.cycles_per_epoch):
            self.collect_cycle()
            self.update_policy()
            self.maybe_update_reward()
            if progress is not None:
                progress(self.config.loop.episodes_per_cycle)
        row = self._metrics(time.perf_counter() - start)
        self.epoch += 1
        row["epoch"] = self.epoch  # epochs completed, as in the checkpoint, train's JSON and eval's
        return row

    def _metrics(self, seconds: float) -> dict[str, Any]:
        s, split = self.stats, self.split
        known = set(self.goals.known)
        imagined = list(self.goals.imagined)
        quality = coverage_precision(imagined, split.test) if imagined else None
        row: dict[str, Any] = {
            "epoch": self.epoch,
            "episodes": self.episodes,
            "seconds": seconds,
            "episodes_per_hour": s.episodes / seconds * 3600 if seconds else float("nan"),
            "updates_per_s": s.updates / s.update_seconds if s.update_seconds else float("nan"),
            "collect_seconds": s.collect_seconds,
            "update_seconds": s.update_seconds,
            "reward_seconds": s.reward_seconds,
            "critic_loss": _mean(s.critic_loss),
            "actor_loss": _mean(s.actor_loss),
            "her_positive": _mean(s.her_positive),
            "reward_f1": s.reward_f1,
            "reward_updates": s.reward_updates,
            "reward_fits": s.reward_fits,
            "reward_restarts_kept": s.reward_restarts_kept,
            "ic_train": s.ic_train,
            "ic_test": s.ic_test,
            "ic_extra": s.ic_extra,
            "known_train": len(known & set(split.train)),
            "known": len(known),
            "imagined": len(imagined),
            "imagined_test": len(set(imagined) & set(split.test)),
            "imagination_coverage": quality.coverage if quality else 0.0,
            "imagination_precision": quality.precision if quality else 0.0,
        }
        episodes_per_goal = self.config.loop.eval_episodes_per_goal
        if episodes_per_goal > 0:
            predicates = self.config.loop.eval_predicates
            goals = [g for g in (*self.split.train, *self.split.test) if g.split()[0] in predicates]
            result = evaluate(self.policy, self.config.loop.backend, episodes_per_goal=episodes_per_goal,
                              seed=10_000 + self.epoch, goals=goals)
            row.update({"sr_train": result.sr_train, "sr_test": result.sr_test})
            row.update({f"sr_{t}": result.sr_by_type[t] for t in TYPE_NAMES})
            row.update({f"sr_{p.lower()}": v for p, v in result.sr_by_predicate.items()})
        return row

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue the run exactly (networks, optimisers, memories, generator states)."""
        return {
            "epoch": self.epoch,
            "episodes": self.episodes,
            "last_reward_update": self.last_reward_update,
            "reward_updates": self.reward_updates,
            "reward_optimizer": None if self.reward_trainer is None else self.reward_trainer.optimizer.state_dict(),
            "reward_f1": self.stats.reward_f1,
            "learner": self.learner.state_dict(),
            "reward_model": self.reward_model.state_dict(),
            "reward_memory": self.reward_memory.state_dict(),
            "replay": self.replay.state_dict(),
            "goals": self.goals.state_dict(),
            "sampler": self.sampler.state_dict(),
            "imaginer": getattr(self.imaginer, "__self__", None),
            "rng": self.rng.bit_generator.state,
            "env_rng": self.env.unwrapped.np_random.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.epoch, self.episodes = int(state["epoch"]), int(state["episodes"])
        self.last_reward_update = int(state["last_reward_update"])
        # checkpoints before the counter: any update done shows as a non-zero last update
        self.reward_updates = int(state.get("reward_updates", int(self.last_reward_update > 0)))
        if self.reward_trainer is not None and state.get("reward_optimizer") is not None:
            self.reward_trainer.optimizer.load_state_dict(state["reward_optimizer"])
        self.stats = EpochStats(reward_f1=state["reward_f1"])
        self.learner.load_state_dict(state["learner"])
        self.reward_model.load_state_dict(state["reward_model"])
        self.reward_model.mark_updated()
        if self.judgements is not None:
            self.judgements.clear()
        if isinstance(state["reward_memory"], RewardMemory):  # checkpoints before the compact format
            self.reward_memory = state["reward_memory"]
        else:
            self.reward_memory.load_state_dict(state["reward_memory"])
        self.replay.load_state_dict(state["replay"])
        if state["imaginer"] is not None:
            self.imaginer = state["imaginer"].update
            self.goals.imaginer = self.imaginer
        self.goals.load_state_dict(state["goals"])
        self.sampler.load_state_dict(state["sampler"])
        self.rng.bit_generator.state = state["rng"]
        self.env.unwrapped.np_random.bit_generator.state = state["env_rng"]
        torch.set_rng_state(state["torch_rng"])

    def close(self) -> None:
        self.env.close()


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if values else float("nan")
