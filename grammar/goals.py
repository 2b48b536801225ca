"""Goal values, their parser, and the goal grammar that generates the achievable set G_A
(docs/language.md, Goal grammar)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from grammar.vocabulary import ANY, DEFAULT_VOCABULARY, THING, Vocabulary


class GoalError(ValueError):
    """A goal string that the grammar does not accept; the message names the offending word and what was expected."""


def _listing(words: tuple[str, ...] | list[str]) -> str:
    return ", ".join(words)


@dataclass(frozen=True, order=True)
class Goal:
    """A goal of the Playground language.

    ``predicate`` is Go, Grasp or Grow. For Go, ``target`` is a zone and ``color`` is ``None``. For Grasp/Grow,
    ``color`` is a color or ``"any"`` and ``target`` an object name or ``"thing"`` (``thing`` requires a color).
    """

    predicate: str
    color: str | None
    target: str

    def __str__(self) -> str:
        if self.predicate == "Go":
            return f"Go {self.target}"
        if self.target == THING:
            return f"{self.predicate} {ANY} {self.color} {THING}"
        return f"{self.predicate} {self.color} {self.target}"

    @property
    def words(self) -> tuple[str, ...]:
        """The goal's lowercase tokens, as the language encoder sees them."""
        return tuple(str(self).lower().split())

    def matches_object(self, object_type: str, color: str, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> bool:
        """Whether a Grasp/Grow goal refers to an object of this type and color."""
        if self.predicate == "Go":
            return False
        if self.color != ANY and self.color != color:
            return False
        return self.target == THING or self.target in vocabulary.names_of(object_type)

    def is_achievable(self, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> bool:
        """Grow goals on furniture or supplies parse but can never be achieved."""
        if self.predicate != "Grow" or self.target == THING:
            return True
        return self.target in vocabulary.growable_names


def parse(text: str, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> Goal:
    """Parse a goal string such as ``"Grasp any red thing"``; raises :class:`GoalError` naming the bad word."""
    tokens = text.split()
    if not tokens:
        raise GoalError(f"empty goal: a goal starts with a predicate ({_listing(vocabulary.predicates)})")
    predicate, rest = tokens[0], tokens[1:]
    if predicate not in vocabulary.predicates:
        raise GoalError(f"unknown word {predicate!r} in {text!r}: predicates are {_listing(vocabulary.predicates)}")
    if predicate == "Go":
        return _parse_go(text, rest, vocabulary)
    colors = (*vocabulary.colors, ANY)
    if not rest:
        raise GoalError(f"{text!r} is incomplete: {predicate} takes a color ({_listing(colors)}) and a name")
    if rest[0] not in colors:
        raise GoalError(f"unknown word {rest[0]!r} in {text!r}: colors are {_listing(colors)}")
    if rest[0] == ANY and len(rest) == 3:
        if rest[1] not in vocabulary.colors:
            raise GoalError(f"unknown word {rest[1]!r} in {text!r}: colors are {_listing(vocabulary.colors)}")
        if rest[2] != THING:
            raise GoalError(f"unexpected word {rest[2]!r} in {text!r}: 'any <color>' is followed by '{THING}'")
        return Goal(predicate, rest[1], THING)
    if len(rest) != 2:
        raise GoalError(
            f"{text!r} has {len(tokens)} words: expected '{predicate} <color> <name>', '{predicate} any <name>' "
            f"or '{predicate} any <color> thing'"
        )
    if rest[1] not in vocabulary.names:
        raise GoalError(f"unknown word {rest[1]!r} in {text!r}: names are {_listing(vocabulary.names)}")
    return Goal(predicate, rest[0], rest[1])


def _parse_go(text: str, rest: list[str], vocabulary: Vocabulary) -> Goal:
    zone_words = sorted({w for z in vocabulary.zones for w in z.split()})
    for word in rest:
        if word not in zone_words:
            raise GoalError(f"unknown word {word!r} in {text!r}: zones are {_listing(vocabulary.zones)}")
    zone = " ".join(rest)
    if zone not in vocabulary.zones:
        raise GoalError(f"{zone!r} in {text!r} is not a zone: zones are {_listing(vocabulary.zones)}")
    return Goal("Go", None, zone)


def object_goals(predicate: str, color: str, names: tuple[str, ...]) -> list[Goal]:
    """Every goal of ``predicate`` that an object of ``color`` with these ``names`` satisfies
    (docs/playground.md, Descriptions)."""
    return [Goal(predicate, color, n) for n in names] + [Goal(predicate, ANY, n) for n in names] + [
        Goal(predicate, color, THING)
    ]


@cache
def achievable_goals(vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> tuple[Goal, ...]:
    """G_A: every achievable goal, in grammar order (Go, then Grasp, then Grow; 255 for the default vocabulary)."""
    goals = [Goal("Go", None, z) for z in vocabulary.zones]
    for predicate, names in (("Grasp", vocabulary.names), ("Grow", vocabulary.growable_names)):
        goals += [Goal(predicate, c, n) for n in names for c in vocabulary.colors]
        goals += [Goal(predicate, c, THING) for c in vocabulary.colors]
        goals += [Goal(predicate, ANY, n) for n in names]
    return tuple(goals)


@cache
def extra_strings(vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> tuple[str, ...]:
    """The 'Attempted grow …' strings: supplies brought to furniture or to other supplies (not goals)."""
    names: list[str] = []
    for object_type in vocabulary.types:
        category = vocabulary.category_of[object_type]
        if category in vocabulary.growable_categories:
            continue
        names += [n for n in vocabulary.names_of(object_type) if n not in names]
    out = [f"Attempted grow {c} {n}" for n in names for c in vocabulary.colors]
    out += [f"Attempted grow {ANY} {c} {THING}" for c in vocabulary.colors]
    out += [f"Attempted grow {ANY} {n}" for n in names]
    return tuple(out)
