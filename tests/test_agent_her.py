"""Hindsight relabelling: 50% positives when available, kept-goal rewards, s_t vs s_{t+1}, current embeddings,
imagined candidates, pluggable scorers."""

import numpy as np
import pytest
import torch

from imagine_phys.agent.her import (
    DescriptionOracleScorer,
    EmbeddingTable,
    HERConfig,
    LearnedRewardScorer,
    PredicateOracleScorer,
    RewardOn,
    draw_candidates,
    relabel,
)
from imagine_phys.agent.replay import EpisodeReplay, ReplayConfig
from imagine_phys.envs.observation import object_offset

T = 50
KNOWN = [f"pos {k}" for k in range(5)] + [f"neg {k}" for k in range(5)] + ["late"]


def make_replay(n: int = 40, goals: list[list[str]] | None = None) -> EpisodeReplay:
    """Episodes whose state column 1 is t; column 0 the episode id; features 10..19 random per step."""
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((n, T + 1, 240)).astype(np.float32)
    obs[:, :, 0] = np.arange(n)[:, None]
    obs[:, :, 1] = np.arange(T + 1)[None, :]
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=n))
    replay.add_episodes(obs, rng.uniform(-1, 1, (n, T, 3)), goals or [["neg 0", "neg 1", "late"]] * n)
    return replay


def predicate(states: np.ndarray, goal: str) -> np.ndarray:
    """'pos *' always reached, 'neg *' never, 'late' once t > 25."""
    if goal.startswith("pos"):
        return np.ones(len(states), dtype=bool)
    if goal == "late":
        return states[:, 1] > 25
    return np.zeros(len(states), dtype=bool)


def table(goals: list[str], seed: int = 0) -> EmbeddingTable:
    return EmbeddingTable(goals, torch.randn(len(goals), 100, generator=torch.Generator().manual_seed(seed)))


def dot_reward(states: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
    """A learned-reward stand-in: sigmoid of a state-feature · embedding product, all pairs."""
    return torch.sigmoid(4.0 * states[:, 10:20] @ emb[:, :10].T)


def dot_paired(states: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
    return torch.sigmoid(4.0 * (states[:, 10:20] * emb[:, :10]).sum(1))


DEFAULT = HERConfig()


def run(replay, scorer, embed, *, known=KNOWN, imagined=(), seed=0, batch=256, config=DEFAULT):
    rng = np.random.default_rng(seed)
    sample = replay.sample(batch, rng)
    out = relabel(
        sample, replay.goal_names, scorer=scorer, embed=embed, known=known, imagined=imagined, rng=rng, config=config
    )
    return sample, *out


def test_half_the_batch_is_positive_when_positives_exist() -> None:
    replay = make_replay(goals=[["neg 0", "neg 1"]] * 40)
    sample, batch, info = run(replay, PredicateOracleScorer(predicate), table(KNOWN))
    assert info.relabelled.sum() == 128
    assert info.positive_available[info.relabelled].all() and not info.positive_available[~info.relabelled].any()
    assert (batch.reward == 0).sum() == 128  # kept goals are all negatives here
    assert info.positive[info.relabelled].all()
    rows = np.flatnonzero(info.relabelled)
    assert all(predicate(sample.next_obs[[b]], info.goals[b])[0] for b in rows)  # each substitute is reached
    assert set(batch.reward.tolist()) == {0.0, -1.0}


def test_relabelled_rows_take_negatives_when_nothing_is_reached() -> None:
    replay = make_replay(goals=[["neg 0"]] * 40)
    negatives = [g for g in KNOWN if g.startswith("neg")]
    _, batch, info = run(replay, PredicateOracleScorer(predicate), table(KNOWN), known=negatives)
    assert info.relabelled.sum() == 128 and not info.positive_available.any()
    assert (batch.reward == -1).all()
    assert len(set(info.goals[info.relabelled])) > 1  # random candidates, not one fixed goal


@pytest.mark.parametrize("reward_on", [RewardOn.NEXT, RewardOn.CURRENT])
def test_kept_goals_are_judged_on_the_chosen_state(reward_on: RewardOn) -> None:
    replay = make_replay(goals=[["late"]] * 40)
    negatives = [g for g in KNOWN if g.startswith("neg")]
    config = HERConfig(reward_on=reward_on)
    sample, batch, info = run(
        replay, PredicateOracleScorer(predicate), table(KNOWN), known=negatives, config=config, batch=2048
    )
    kept = ~info.relabelled
    t_judged = sample.t + 1 if reward_on is RewardOn.NEXT else sample.t
    np.testing.assert_array_equal(info.positive[kept], t_judged[kept] > 25)
    np.testing.assert_array_equal(batch.reward.numpy(), info.positive - 1.0)
    boundary = kept & (sample.t == 25)
    assert boundary.any() and (info.positive[boundary] == (reward_on is RewardOn.NEXT)).all()


def test_batches_carry_the_current_embeddings() -> None:
    replay = make_replay()
    scorer = LearnedRewardScorer(dot_reward, dot_paired)
    before = table(KNOWN, seed=1)
    _, batch, info = run(replay, scorer, before)
    torch.testing.assert_close(batch.goal_emb, before(list(info.goals)))
    # The encoder changes: every goal's embedding moves. Same draws, different relabelling.
    after = table(KNOWN, seed=2)
    _, batch2, info2 = run(replay, scorer, after)
    torch.testing.assert_close(batch2.goal_emb, after(list(info2.goals)))
    assert np.array_equal(info.relabelled, info2.relabelled)  # the same rng draws...
    assert not np.array_equal(info.goals, info2.goals) or not np.array_equal(info.positive, info2.positive)
    # ...and a single goal's embedding decides its reward: flip 'late' and its kept rows flip.
    flipped = EmbeddingTable(
        KNOWN, torch.where(torch.tensor([g == "late" for g in KNOWN])[:, None], -before.vectors, before.vectors)
    )
    _, _, info3 = run(replay, scorer, flipped)
    late = ~info.relabelled & (info.goals == "late")
    assert late.any()
    np.testing.assert_array_equal(info3.positive[late], ~info.positive[late])


def test_learned_scorer_agrees_with_and_without_a_paired_call() -> None:
    replay = make_replay()
    embed = table(KNOWN, seed=3)
    _, batch_a, info_a = run(replay, LearnedRewardScorer(dot_reward, dot_paired), embed)
    _, batch_b, info_b = run(replay, LearnedRewardScorer(dot_reward), embed)
    np.testing.assert_array_equal(info_a.positive, info_b.positive)
    assert torch.equal(batch_a.reward, batch_b.reward)
    assert 0 < info_a.positive.mean() < 1


def test_description_and_predicate_oracles_agree() -> None:
    replay = make_replay()

    def describe(states: np.ndarray) -> list[set[str]]:
        return [{g for g in KNOWN if predicate(s[None], g)[0]} for s in states]

    embed = table(KNOWN)
    _, batch_a, info_a = run(replay, PredicateOracleScorer(predicate), embed)
    _, batch_b, info_b = run(replay, DescriptionOracleScorer(describe), embed)
    np.testing.assert_array_equal(info_a.goals, info_b.goals)
    assert torch.equal(batch_a.reward, batch_b.reward)


def test_candidates_are_half_imagined_once_imagination_is_on() -> None:
    rng = np.random.default_rng(0)
    imagined = [f"im {k}" for k in range(30)]
    picks = draw_candidates(KNOWN, imagined, 50, 0.5, rng)
    assert len(picks) == 50 and sum(p.startswith("im") for p in picks) == 25
    assert len(set(p for p in picks if p.startswith("im"))) == 25  # without replacement when possible
    assert not any(p.startswith("im") for p in draw_candidates(KNOWN, (), 50, 0.5, rng))
    assert all(p.startswith("im") for p in draw_candidates((), imagined, 10, 0.5, rng))
    # Relabelling towards imagined goals the reward judges reached.
    replay = make_replay(goals=[["neg 0"]] * 40)
    scorer = PredicateOracleScorer(lambda s, g: np.full(len(s), g.startswith("im")))
    _, _, info = run(replay, scorer, table(KNOWN + imagined), imagined=imagined)
    assert all(g.startswith("im") for g in info.goals[info.relabelled])


def test_each_group_relabels_its_own_half() -> None:
    replay = make_replay(goals=[["neg 0"]] * 40)
    config = HERConfig(group_size=256)
    _, batch, info = run(replay, PredicateOracleScorer(predicate), table(KNOWN), batch=768, config=config)
    assert batch.obs.shape == (768, 240) and batch.goal_emb.shape == (768, 100)
    assert [int(info.relabelled[k : k + 256].sum()) for k in (0, 256, 512)] == [128, 128, 128]


def test_slot_shuffling_moves_object_blocks_consistently() -> None:
    replay = make_replay()
    for slot in range(3):
        replay.obs[:, :, object_offset(slot)] = 100 + slot  # a slot marker in o_t
    sample, batch, _ = run(replay, PredicateOracleScorer(predicate), table(KNOWN), config=HERConfig(shuffle_slots=True))
    markers = batch.obs[:, [object_offset(s) for s in range(3)]]
    next_markers = batch.next_obs[:, [object_offset(s) for s in range(3)]]
    assert torch.equal(markers, next_markers)
    assert torch.equal(markers.sort(dim=1).values, torch.tensor([100.0, 101.0, 102.0]).expand(256, -1))
    assert (markers[:, 0] != 100).any()
    torch.testing.assert_close(batch.obs[:, 1], torch.from_numpy(sample.t).float())  # body untouched


def test_embedding_table_reports_missing_goals() -> None:
    with pytest.raises(KeyError, match="Go nowhere"):
        table(KNOWN)(["Go nowhere"])
    mapping = {"a": torch.ones(100), "b": torch.zeros(100)}
    assert torch.equal(EmbeddingTable.from_mapping(mapping)(["b", "a"])[1], torch.ones(100))


EVERY_ROW = HERConfig(relabel_every_row=True)


def test_every_row_mode_gives_half_positives_and_the_rest_unreached_candidates() -> None:
    replay = make_replay(goals=[["neg 0", "pos 0"]] * 40)
    sample, batch, info = run(replay, PredicateOracleScorer(predicate), table(KNOWN), config=EVERY_ROW)
    assert info.relabelled.all()  # every row reaches some candidate and misses another: all relabelled
    assert info.positive.sum() == 128 and (batch.reward == 0).sum() == 128
    reached = np.array([predicate(sample.next_obs[[b]], info.goals[b])[0] for b in range(256)])
    assert (reached == info.positive).all()  # positives reach their new goal, negatives miss theirs
    assert len(set(info.goals[~info.positive])) > 1


def test_every_row_mode_keeps_rows_that_reach_every_candidate_and_caps_positives() -> None:
    replay = make_replay(goals=[["pos 1"]] * 40)
    positives = [g for g in KNOWN if g.startswith("pos")]
    _, batch, info = run(replay, PredicateOracleScorer(predicate), table(KNOWN), known=positives, config=EVERY_ROW)
    # half take a reached candidate; the other half have no unreached candidate and keep their (reached) goal
    assert info.relabelled.sum() == 128 and info.positive[info.relabelled].all()
    assert (info.goals[~info.relabelled] == "pos 1").all() and (batch.reward == 0).all()


def test_every_row_mode_with_few_positive_rows_turns_the_rest_into_negatives() -> None:
    replay = make_replay(goals=[["neg 0"]] * 40)
    # only 'late' can be reached, by rows with t > 25 (about half of them): fewer than half the rows are positive
    _, batch, info = run(replay, PredicateOracleScorer(predicate), table(KNOWN), known=["late", "neg 0", "neg 1"],
                         config=EVERY_ROW)
    assert info.relabelled.all()
    assert (info.positive == info.positive_available).all() or info.positive.sum() == 128
    assert 0 < info.positive.sum() <= 128
    assert ((batch.reward == 0).numpy() == info.positive).all()
