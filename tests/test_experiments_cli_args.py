"""Argument helpers of the experiment scripts (``imagine_phys.cli.script_args``): ``--set KEY=VALUE``
overrides (JSON values, dotted keys into a config section) and seed lists."""

from __future__ import annotations

import argparse

import pytest

from imagine_phys.cli.script_args import parse_seeds, parse_set


def test_set_parses_json_values_keeps_strings_and_nests_dotted_keys() -> None:
    overrides = parse_set(["epochs=3", "imagination=cgh", "noise_eps=0.2", "reward_train.max_epochs=20",
                           "reward_train.early_stop=false", "goals=[1, 2]", "name=a=b"])
    assert overrides == {"epochs": 3, "imagination": "cgh", "noise_eps": 0.2, "goals": [1, 2], "name": "a=b",
                         "reward_train": {"max_epochs": 20, "early_stop": False}}
    assert parse_set(None) == {} and parse_set([]) == {}


@pytest.mark.parametrize("bad", ["epochs", "=3", ""])
def test_set_without_key_or_value_separator_is_refused(bad: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="KEY=VALUE"):
        parse_set([bad])


def test_seeds_from_lists_and_ranges() -> None:
    assert parse_seeds("0,1,2") == (0, 1, 2)
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("7,1-2") == (7, 1, 2) and parse_seeds("5") == (5,)
    with pytest.raises(ValueError):
        parse_seeds("a")
