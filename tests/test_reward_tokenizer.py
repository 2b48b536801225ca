"""Tokenizer: vocabulary layout, one-hot shapes and padding, unknown-word policy."""

import pytest
import torch

from grammar.vocabulary import DEFAULT_VOCABULARY
from imagine_phys.reward.tokenizer import Tokenizer


@pytest.fixture(scope="module")
def tok() -> Tokenizer:
    return Tokenizer()


def test_vocabulary_has_padding_at_zero(tok: Tokenizer) -> None:
    assert tok.size == len(DEFAULT_VOCABULARY.words) + 1 == 51
    assert sorted(tok.word_to_id.values()) == list(range(1, 51))
    assert tok.word_to_id[DEFAULT_VOCABULARY.words[0]] == 1
    assert "flower" in tok.word_to_id  # a test-only word is still in the vocabulary


def test_one_hot_shape_positions_and_right_padding(tok: Tokenizer) -> None:
    goals = ["Go top left", "Grasp any red thing", "Grow any living_thing", "grasp BLUE cat"]
    x = tok.encode(goals)
    assert x.shape == (4, 4, 51) and x.dtype == torch.float32
    assert x[:, :, 0].sum() == 0  # column 0 (padding) is never set
    lengths = x.sum(dim=(1, 2)).tolist()
    assert lengths == [3, 4, 3, 3]
    for row, goal in enumerate(goals):
        words = goal.lower().split()
        for t, word in enumerate(words):
            assert x[row, t].argmax().item() == tok.word_to_id[word]
            assert x[row, t].sum() == 1
        assert torch.all(x[row, len(words) :] == 0)  # right-padded with zero vectors


def test_unknown_word_raises_naming_word_and_vocabulary(tok: Tokenizer) -> None:
    with pytest.raises(ValueError, match=r"'unicorn'.*vocabulary.*'algae'"):
        tok.encode(["Grasp red unicorn"])


def test_unknown_zero_encodes_all_zero_row(tok: Tokenizer) -> None:
    x = tok.encode(["Grasp red unicorn"], unknown="zero")
    known = tok.encode(["Grasp red"])
    assert torch.equal(x, known)  # the unseen word is an all-zero row, like padding
    assert tok.ids(["Grasp red unicorn"], unknown="zero")[0, 2] == -1


def test_rejects_too_long_empty_and_bad_policy(tok: Tokenizer) -> None:
    with pytest.raises(ValueError, match="max_len"):
        tok.encode(["Grasp any red cat thing"])
    with pytest.raises(ValueError, match="empty"):
        tok.encode([" "])
    with pytest.raises(ValueError, match="unknown must be"):
        tok.encode(["Go top"], unknown="skip")  # type: ignore[arg-type]


def test_empty_batch(tok: Tokenizer) -> None:
    assert tok.encode([]).shape == (0, 4, 51)
