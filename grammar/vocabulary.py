"""The IMAGINE vocabulary, defined once (docs/language.md, Vocabulary).

Every other list in the project (goal grammar, split, tokenizer words, scene sampling, observation one-hot order)
is derived from a :class:`Vocabulary`. Adding an object type is one entry in ``TYPES_BY_CATEGORY``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

#: Base categories and the object types they hold. The one table of the project.
TYPES_BY_CATEGORY: dict[str, tuple[str, ...]] = {
    "animal": ("dog", "cat", "chameleon", "human", "fly", "parrot", "mouse", "lion", "pig", "cow"),
    "plant": ("cactus", "carnivorous", "flower", "tree", "bush", "grass", "algae", "tea", "rose", "bonsai"),
    "furniture": ("door", "chair", "desk", "lamp", "table", "cupboard", "sink", "window", "sofa", "carpet"),
    "supply": ("food", "water"),
}
#: Union categories: a name that covers several base categories.
UNION_CATEGORIES: dict[str, tuple[str, ...]] = {"living_thing": ("animal", "plant")}
COLORS: tuple[str, ...] = ("red", "blue", "green")
ZONES: tuple[str, ...] = (
    "center", "top", "bottom", "left", "right", "top left", "top right", "bottom left", "bottom right",
)
PREDICATES: tuple[str, ...] = ("Go", "Grasp", "Grow")
#: Categories whose members can grow (the Grow predicate is achievable on them).
GROWABLE_CATEGORIES: tuple[str, ...] = ("animal", "plant")
#: Which supplies make a category grow (docs/playground.md, Growth: animals eat food or drink water, plants need water).
GROWTH_SUPPLIES: dict[str, tuple[str, ...]] = {"animal": ("food", "water"), "plant": ("water",)}
ANY = "any"
THING = "thing"


@dataclass(frozen=True)
class Vocabulary:
    """All words of the Playground language and the relations between them."""

    types_by_category: dict[str, tuple[str, ...]] = field(default_factory=lambda: dict(TYPES_BY_CATEGORY))
    union_categories: dict[str, tuple[str, ...]] = field(default_factory=lambda: dict(UNION_CATEGORIES))
    colors: tuple[str, ...] = COLORS
    zones: tuple[str, ...] = ZONES
    predicates: tuple[str, ...] = PREDICATES
    growable_categories: tuple[str, ...] = GROWABLE_CATEGORIES
    growth_supplies: dict[str, tuple[str, ...]] = field(default_factory=lambda: dict(GROWTH_SUPPLIES))

    def __hash__(self) -> int:  # dict fields are not hashable; the vocabulary is identified by its content
        return hash(repr(self))

    @cached_property
    def base_categories(self) -> tuple[str, ...]:
        """Categories every type belongs to exactly one of (animal, plant, furniture, supply)."""
        return tuple(self.types_by_category)

    @cached_property
    def categories(self) -> tuple[str, ...]:
        """Base categories then union categories: the category words of the language."""
        return self.base_categories + tuple(self.union_categories)

    @cached_property
    def types(self) -> tuple[str, ...]:
        """Object types in table order."""
        return tuple(t for types in self.types_by_category.values() for t in types)

    @cached_property
    def types_sorted(self) -> tuple[str, ...]:
        """Object types in alphabetical order: the order of the observation's type one-hot
        (docs/observation.md, Type one-hot)."""
        return tuple(sorted(self.types))

    @cached_property
    def category_of(self) -> dict[str, str]:
        """Base category of each type."""
        return {t: c for c, types in self.types_by_category.items() for t in types}

    def types_of(self, category: str) -> tuple[str, ...]:
        """Types covered by a base or union category."""
        if category in self.types_by_category:
            return self.types_by_category[category]
        return tuple(t for c in self.union_categories[category] for t in self.types_by_category[c])

    def names_of(self, object_type: str) -> tuple[str, ...]:
        """Every name of an object: its type, its base category, then the union categories containing it."""
        base = self.category_of[object_type]
        unions = tuple(u for u, members in self.union_categories.items() if base in members)
        return (object_type, base, *unions)

    @cached_property
    def names(self) -> tuple[str, ...]:
        """All object names: types then categories (37 for the default vocabulary)."""
        return self.types + self.categories

    def types_named(self, name: str) -> tuple[str, ...]:
        """Types an object name refers to (a type names itself)."""
        if name in self.category_of:
            return (name,)
        return self.types_of(name)

    @cached_property
    def growable_types(self) -> tuple[str, ...]:
        return tuple(t for c in self.growable_categories for t in self.types_by_category[c])

    @cached_property
    def growable_names(self) -> tuple[str, ...]:
        """Names of things that can grow: growable types, their categories, and unions made only of them."""
        unions = tuple(
            u for u, members in self.union_categories.items() if all(m in self.growable_categories for m in members)
        )
        return self.growable_types + self.growable_categories + unions

    def grows_with(self, object_type: str, supply_type: str) -> bool:
        """Whether an object of ``object_type`` grows when touching a supply of ``supply_type``."""
        return supply_type in self.growth_supplies.get(self.category_of[object_type], ())

    @cached_property
    def words(self) -> tuple[str, ...]:
        """Every lowercase word the goal grammar can produce (zone phrases split into words), sorted."""
        words: set[str] = {p.lower() for p in self.predicates} | set(self.colors) | set(self.names)
        words |= {w for z in self.zones for w in z.split()} | {ANY, THING}
        return tuple(sorted(words))

    def with_type(self, category: str, object_type: str) -> Vocabulary:
        """A copy with one more object type in ``category`` (used to show the vocabulary is one table)."""
        table = dict(self.types_by_category)
        table[category] = table[category] + (object_type,)
        return Vocabulary(
            types_by_category=table,
            union_categories=dict(self.union_categories),
            colors=self.colors,
            zones=self.zones,
            predicates=self.predicates,
            growable_categories=self.growable_categories,
            growth_supplies=dict(self.growth_supplies),
        )


#: The vocabulary of the paper; the default everywhere.
DEFAULT_VOCABULARY = Vocabulary()
