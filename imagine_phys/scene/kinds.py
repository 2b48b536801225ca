"""Physical kinds of objects shared by both backends: what grows with what (docs/playground.md, Growth).

Backends never see type names; the scene model maps each type to one of these codes through the vocabulary.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary


class Kind(IntEnum):
    """Growth-relevant kind of an object."""

    ANIMAL = 0
    PLANT = 1
    FURNITURE = 2
    FOOD = 3
    WATER = 4


def kind_of(object_type: str, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> Kind:
    """The kind code of an object type."""
    category = vocabulary.category_of[object_type]
    if category == "supply":
        return Kind.FOOD if object_type == "food" else Kind.WATER
    return Kind[category.upper()]


def grows_with_table(vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> np.ndarray:
    """Boolean table ``[living_kind, supply_kind]``: touching that supply makes the object grow (from the vocab)."""
    table = np.zeros((len(Kind), len(Kind)), dtype=bool)
    for category, supplies in vocabulary.growth_supplies.items():
        for supply in supplies:
            table[Kind[category.upper()], kind_of(supply, vocabulary)] = True
    return table


#: GROWS_WITH[living_kind, supply_kind] for the default vocabulary.
GROWS_WITH = grows_with_table()
#: IS_SUPPLY[kind]: food and water.
IS_SUPPLY = np.isin(np.arange(len(Kind)), [Kind.FOOD, Kind.WATER])
