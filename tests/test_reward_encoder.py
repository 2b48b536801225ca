"""Language encoder: embedding = last-step LSTM output; the embedding cache follows the weights."""

import pytest
import torch

from imagine_phys.reward.encoder import EmbeddingCache, LanguageEncoder
from imagine_phys.reward.models import RewardModel, RewardModelConfig
from imagine_phys.reward.tokenizer import Tokenizer

GOALS = ["Go top", "Grasp any red thing", "Grow blue cat", "Go bottom left"]


def make() -> tuple[LanguageEncoder, EmbeddingCache]:
    torch.manual_seed(0)
    encoder = LanguageEncoder()
    return encoder, EmbeddingCache(encoder, Tokenizer())


def test_embedding_is_output_after_all_padded_steps() -> None:
    encoder, _ = make()
    x = Tokenizer().encode(GOALS)
    out, (h_n, _) = encoder.lstm(x)
    emb = encoder(x)
    assert emb.shape == (4, 100)
    torch.testing.assert_close(emb, h_n[0])
    # padding steps matter: the 2-word goal's embedding is not its output after 2 steps
    assert not torch.allclose(emb[0], out[0, 1])


def test_cache_hits_and_matches_fresh_computation() -> None:
    encoder, cache = make()
    first = cache.get(GOALS)
    assert cache.misses == 4
    again = cache.get(list(reversed(GOALS)) + GOALS[:1])
    assert cache.misses == 4  # nothing recomputed
    torch.testing.assert_close(again[:4], first.flip(0))
    with torch.no_grad():
        torch.testing.assert_close(first, encoder(Tokenizer().encode(GOALS)))
    assert not first.requires_grad


def test_cache_invalidated_by_optimizer_step() -> None:
    encoder, cache = make()
    before = cache.get(GOALS)
    optimizer = torch.optim.Adam(encoder.parameters(), lr=1e-2)
    encoder(Tokenizer().encode(GOALS)).sum().backward()
    optimizer.step()  # no explicit bump: parameter version counters change
    after = cache.get(GOALS)
    assert cache.misses == 8
    assert not torch.allclose(before, after)
    with torch.no_grad():
        torch.testing.assert_close(after, encoder(Tokenizer().encode(GOALS)))


def test_cache_invalidated_by_bump_and_load_state_dict() -> None:
    encoder, cache = make()
    cache.get(GOALS)
    encoder.bump_version()
    cache.get(GOALS)
    assert cache.misses == 8
    other = LanguageEncoder()
    encoder.load_state_dict(other.state_dict())
    loaded = cache.get(GOALS)
    assert cache.misses == 12
    with torch.no_grad():
        torch.testing.assert_close(loaded, other(Tokenizer().encode(GOALS)))


def test_the_bag_encoder_sums_word_vectors_and_ignores_order_and_padding() -> None:
    model = RewardModel(RewardModelConfig(encoder="bag", seed=0))
    a, b, c = model.encode(["Grow red dog", "Grow dog red", "Grasp red dog"])
    torch.testing.assert_close(a, b)  # word order does not matter
    grow, grasp = model.encode(["Grow", "Grasp"])
    torch.testing.assert_close(a - c, grow - grasp)  # a sum of word vectors: swapping a word moves it by theirs
    assert not torch.allclose(a, c)
    with pytest.raises(ValueError, match="encoder kind must be one of"):
        RewardModel(RewardModelConfig(encoder="gru", seed=0))  # type: ignore[arg-type]


def test_the_default_encoder_is_still_the_seeded_lstm() -> None:
    default, explicit = RewardModel(RewardModelConfig(seed=3)), RewardModel(RewardModelConfig(seed=3, encoder="lstm"))
    assert hasattr(default.encoder, "lstm") and not hasattr(default.encoder, "words")
    for p, q in zip(default.parameters(), explicit.parameters(), strict=True):
        assert torch.equal(p, q)
