"""The social partner's words: descriptions of an episode's outcome (docs/playground.md, Descriptions), from a symbolic
record."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache, lru_cache

from grammar.goals import Goal, achievable_goals, extra_strings, object_goals
from grammar.split import PAPER_SPLIT, SplitSpec, make_split
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary

#: Half-width of the band around an axis that belongs to neither side (left/right, top/bottom).
SIDE_MARGIN = 0.05
#: Distance from the axes beyond which a position is in a corner; also the half-width of the center zone.
CORNER_MARGIN = 0.25
#: Minimal size increase that counts as growth.
GROWTH_EPSILON = 0.001
ATTEMPTED_GROW = "Attempted grow"


@dataclass(frozen=True)
class ObjectOutcome:
    """What the social partner sees of one object at the end of an episode."""

    type: str
    color: str
    initial_size: float
    final_size: float
    held: bool = False


@dataclass(frozen=True)
class Outcome:
    """The symbolic outcome of an episode: objects in slot order, contacts between them, the agent's position."""

    objects: tuple[ObjectOutcome, ...]
    agent_position: tuple[float, float]
    contacts: frozenset[tuple[int, int]] = field(default_factory=frozenset)  # object index pairs in contact


@dataclass(frozen=True)
class Descriptions:
    """Three disjoint sets of strings: train goals, test goals, and extra (non-goal) interactions."""

    train: frozenset[str]
    test: frozenset[str]
    extra: frozenset[str]

    @property
    def goals(self) -> frozenset[str]:
        return self.train | self.test

    def as_lists(self) -> dict[str, list[str]]:
        """Sorted lists keyed ``train``/``test``/``extra`` (the env's ``info["descriptions"]``)."""
        return {"train": sorted(self.train), "test": sorted(self.test), "extra": sorted(self.extra)}


def zones_of(x: float, y: float) -> tuple[str, ...]:
    """Every zone a position is in (zones overlap; every position is in at least one)."""
    zones = []
    if -CORNER_MARGIN < x < CORNER_MARGIN and -CORNER_MARGIN < y < CORNER_MARGIN:
        zones.append("center")
    if y > SIDE_MARGIN:
        zones.append("top")
    if y < -SIDE_MARGIN:
        zones.append("bottom")
    if x < -SIDE_MARGIN:
        zones.append("left")
    if x > SIDE_MARGIN:
        zones.append("right")
    for vertical, sy in (("top", 1.0), ("bottom", -1.0)):
        for horizontal, sx in (("left", -1.0), ("right", 1.0)):
            if sx * x > CORNER_MARGIN and sy * y > CORNER_MARGIN:
                zones.append(f"{vertical} {horizontal}")
    return tuple(zones)


@cache
def _goal_sets(vocabulary: Vocabulary, spec: SplitSpec) -> tuple[frozenset[str], frozenset[str], frozenset[str]]:
    split = make_split(vocabulary, spec)
    return frozenset(split.train), frozenset(split.test), frozenset(extra_strings(vocabulary))


@cache
def _object_strings(predicate: str, object_type: str, color: str, vocabulary: Vocabulary) -> tuple[str, ...]:
    return tuple(str(g) for g in object_goals(predicate, color, vocabulary.names_of(object_type)))


@cache
def _attempted_strings(object_type: str, color: str, vocabulary: Vocabulary) -> tuple[str, ...]:
    return tuple(s.replace("Grow", ATTEMPTED_GROW, 1) for s in _object_strings("Grow", object_type, color, vocabulary))


def describe(
    outcome: Outcome, vocabulary: Vocabulary = DEFAULT_VOCABULARY, spec: SplitSpec = PAPER_SPLIT
) -> Descriptions:
    """The social partner's descriptions of an outcome, split into train / test / extra sets.

    Raises ``RuntimeError`` if a produced string falls outside G_A and the extra set: that would be a rule bug.
    """
    objects = outcome.objects
    grasped = tuple((o.type, o.color) for o in objects if o.held)
    grown = tuple((o.type, o.color) for o in objects if o.final_size - o.initial_size > GROWTH_EPSILON)
    attempted: list[tuple[str, str]] = []
    for i, j in sorted(outcome.contacts):
        for src, dst in ((objects[i], objects[j]), (objects[j], objects[i])):
            if vocabulary.category_of[src.type] == "supply" and dst.type not in vocabulary.growable_types:
                attempted.append((dst.type, dst.color))
    return describe_symbols(zones_of(*outcome.agent_position), grasped, grown, tuple(attempted), vocabulary, spec)


@lru_cache(maxsize=1 << 16)
def describe_symbols(
    zones: tuple[str, ...],
    grasped: tuple[tuple[str, str], ...],
    grown: tuple[tuple[str, str], ...],
    attempted: tuple[tuple[str, str], ...],
    vocabulary: Vocabulary = DEFAULT_VOCABULARY,
    spec: SplitSpec = PAPER_SPLIT,
) -> Descriptions:
    """Descriptions from the outcome's symbols: zones of the agent, (type, color) of the held objects, of the grown
    objects, and of the non-living objects a supply touches. Cached: batched envs call it once per arena per episode.
    """
    said: set[str] = {f"Go {z}" for z in zones}
    for object_type, color in grasped:
        said.update(_object_strings("Grasp", object_type, color, vocabulary))
    for object_type, color in grown:
        said.update(_object_strings("Grow", object_type, color, vocabulary))
    extra: set[str] = set()
    for object_type, color in attempted:
        extra.update(_attempted_strings(object_type, color, vocabulary))
    train_set, test_set, extra_set = _goal_sets(vocabulary, spec)
    train, test = said & train_set, said & test_set
    unknown = (said - train - test) | (extra - extra_set)
    if unknown:
        raise RuntimeError(f"description rules produced strings outside G_A and the extra set: {sorted(unknown)}")
    return Descriptions(frozenset(train), frozenset(test), frozenset(extra))


def goal_satisfied(goal: Goal, outcome: Outcome, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> bool:
    """Whether the social partner would say ``goal`` of this outcome (the oracle reward)."""
    if goal.predicate == "Go":
        return goal.target in zones_of(*outcome.agent_position)
    for obj in outcome.objects:
        happened = obj.held if goal.predicate == "Grasp" else obj.final_size - obj.initial_size > GROWTH_EPSILON
        if happened and goal.matches_object(obj.type, obj.color, vocabulary):
            return True
    return False


def all_describable(vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> frozenset[str]:
    """G_A as strings: every goal some outcome can make the social partner say."""
    return frozenset(str(g) for g in achievable_goals(vocabulary))

