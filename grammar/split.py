"""The train/test split of the paper (docs/language.md, Train/test split): five generalization types define the test
goals."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from grammar.goals import Goal, achievable_goals, parse
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary

TYPE_NAMES: tuple[str, ...] = ("type1", "type2", "type3", "type4", "type5")
TYPE_DESCRIPTIONS: dict[str, str] = {
    "type1": "attribute-object",
    "type2": "object identification",
    "type3": "predicate-category",
    "type4": "predicate-object",
    "type5": "predicate dynamics",
}


@dataclass(frozen=True)
class SplitSpec:
    """What makes a goal a test goal: the words and pairs held out in the paper's Table 1."""

    type1_goals: tuple[str, ...] = ("Grasp blue door", "Grasp green dog", "Grasp red tree", "Grow green dog")
    type2_word: str = "flower"
    type3_grasp_name: str = "animal"
    type4_grasp_name: str = "fly"
    type5_grow_category: str = "plant"


PAPER_SPLIT = SplitSpec()


def generalization_type(
    goal: Goal | str, vocabulary: Vocabulary = DEFAULT_VOCABULARY, spec: SplitSpec = PAPER_SPLIT
) -> str | None:
    """The generalization type (``type1``..``type5``) of a test goal, or ``None`` for a train goal.

    Types are checked in the order 5, 2, 1, 3, 4 so that every goal has exactly one: ``Grow red tree`` is Type 5
    (not Type 1) and the Grow-flower goals are Type 2 (not Type 5).
    """
    goal = parse(goal, vocabulary) if isinstance(goal, str) else goal
    if goal.predicate == "Go":
        return None
    if goal.target == spec.type2_word:
        return "type2"
    plant_names = set(vocabulary.types_of(spec.type5_grow_category)) | {spec.type5_grow_category}
    plant_names |= {u for u, members in vocabulary.union_categories.items() if spec.type5_grow_category in members}
    if goal.predicate == "Grow" and goal.target in plant_names:
        return "type5"
    if str(goal) in spec.type1_goals:
        return "type1"
    if goal.predicate == "Grasp" and goal.target == spec.type3_grasp_name:
        return "type3"
    if goal.predicate == "Grasp" and goal.target == spec.type4_grasp_name:
        return "type4"
    return None


@dataclass(frozen=True)
class Split:
    """G_train and G_test as goal strings, in grammar order, with the type of every test goal."""

    train: tuple[str, ...]
    test_by_type: dict[str, tuple[str, ...]]

    @property
    def test(self) -> tuple[str, ...]:
        return tuple(g for t in TYPE_NAMES for g in self.test_by_type[t])

    def type_of(self, goal: str) -> str | None:
        """Generalization type of a test goal string, ``None`` for anything else."""
        return self._type_index.get(goal)

    @property
    def _type_index(self) -> dict[str, str]:
        return {g: t for t, goals in self.test_by_type.items() for g in goals}


@cache
def make_split(vocabulary: Vocabulary = DEFAULT_VOCABULARY, spec: SplitSpec = PAPER_SPLIT) -> Split:
    """Split G_A into train and test goals (191 / 64 for the default vocabulary)."""
    train: list[str] = []
    test: dict[str, list[str]] = {t: [] for t in TYPE_NAMES}
    for goal in achievable_goals(vocabulary):
        kind = generalization_type(goal, vocabulary, spec)
        (train if kind is None else test[kind]).append(str(goal))
    return Split(train=tuple(train), test_by_type={t: tuple(g) for t, g in test.items()})

