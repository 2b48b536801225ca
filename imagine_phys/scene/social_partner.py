"""The social partner (docs/playground.md, Scene organisation; docs/playground.md, Descriptions): organises scenes for
goals and describes outcomes through ``grammar``.

Organisation works from a goal's *words*, so imagined or unknown goals are handled too: the first color word, type
word and category word are used, words that match nothing are ignored. Descriptions are computed by
``grammar.descriptions.describe_symbols`` (the only copy of the rules); this module only turns batched arrays into
its symbols, with a cache keyed by the symbolic outcome.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from grammar.descriptions import GROWTH_EPSILON, ObjectOutcome, Outcome, describe_symbols
from grammar.split import PAPER_SPLIT, SplitSpec
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.scene.goal_check import ZoneMap
from imagine_phys.scene.model import SceneBatch, SceneConfig, SceneSampler

DescriptionLists = dict[str, list[str]]


@dataclass(frozen=True)
class Template:
    """How to build slot 0 (and the supply slot 1) for a goal: candidate type rows, a color, a supply rule."""

    rows: tuple[int, ...]  # SceneSampler rows slot 0 draws from, uniformly
    color: int  # color id of slot 0, -1 = random
    grow: bool  # slot 1 becomes a supply that grows slot 0
    supplies: tuple[bool, ...]  # supplies allowed by the goal's name (one per supply type)


class SocialPartner:
    """Scene organisation for goals (batched) and end-of-episode descriptions (cached, through ``grammar``)."""

    def __init__(
        self,
        vocabulary: Vocabulary = DEFAULT_VOCABULARY,
        config: SceneConfig | None = None,
        split: SplitSpec = PAPER_SPLIT,
    ) -> None:
        self.vocabulary, self.split = vocabulary, split
        self.sampler = SceneSampler(vocabulary, config or SceneConfig())
        self.zones = ZoneMap(vocabulary)
        types = vocabulary.types_sorted
        self.num_colors = len(vocabulary.colors)
        self.supply_types = vocabulary.types_of("supply")
        self.supply_ids = np.array([types.index(s) for s in self.supply_types], dtype=np.int64)
        self._grows = np.array([[vocabulary.grows_with(t, s) for s in self.supply_types] for t in types])
        self._is_supply = np.array([vocabulary.category_of[t] == "supply" for t in types])
        self._is_growable = np.array([t in vocabulary.growable_types for t in types])
        self._templates: list[Template] = []
        self._template_rows: dict[str | None, int] = {}
        self._descriptions: dict[tuple[int, ...], tuple[tuple[str, ...], ...]] = {}
        self.template(None)

    # ----------------------------------------------------------------------------------------------- organisation
    def template(self, goal: str | None) -> int:
        """Index of the organisation template of a goal string (``None``: a random scene); cached per string."""
        found = self._template_rows.get(goal)
        if found is None:
            found = self._template_rows[goal] = len(self._templates)
            self._templates.append(self._build_template(goal))
            self._pack()
        return found

    def templates(self, goals: Sequence[str | None]) -> np.ndarray:
        """Template indices (M,) of goal strings."""
        return np.array([self.template(g) for g in goals], dtype=np.int64)

    def _build_template(self, goal: str | None) -> Template:
        vocab, sampler = self.vocabulary, self.sampler
        words = [] if goal is None else goal.lower().split()
        first = lambda pool: next((w for w in words if w in pool), None)  # noqa: E731
        color, object_type, category = first(vocab.colors), first(vocab.types), first(vocab.categories)
        grow = bool(words) and words[0] == "grow"
        if object_type is not None:  # a type word wins over a category word
            rows: tuple[int, ...] = (sampler.type_row(object_type),)
        elif category is not None:
            rows = (sampler.category_row(category),)
        elif grow:
            rows = tuple(sampler.category_row(c) for c in vocab.growable_categories)
        else:
            rows = tuple(range(sampler.num_categories))
        word = object_type or category
        named = vocab.types_named(word) if word else ()
        supplies = tuple(all(vocab.grows_with(t, s) for t in named) for s in self.supply_types)
        return Template(rows, -1 if color is None else vocab.colors.index(color), grow, supplies)

    def _pack(self) -> None:
        width = max(len(t.rows) for t in self._templates)
        self._rows = np.array([t.rows + t.rows[:1] * (width - len(t.rows)) for t in self._templates], dtype=np.int64)
        self._num_rows = np.array([len(t.rows) for t in self._templates], dtype=np.int64)
        k = self.sampler.config.num_objects
        self._colors = np.array([[t.color] + [-1] * (k - 1) for t in self._templates], dtype=np.int64)
        self._grow = np.array([t.grow for t in self._templates], dtype=bool)
        self._supplies = np.array([t.supplies for t in self._templates], dtype=bool)

    def organise(self, rng: np.random.Generator, templates: np.ndarray, shuffle: bool = False) -> SceneBatch:
        """Scenes (M arenas) organised for goals given by template indices (M,)
        (docs/playground.md, Scene organisation).

        Slot 0 is built from the goal's words (missing attributes at random); for a Grow goal slot 1 is a supply
        that makes slot 0 grow (water for plants and for ``living_thing``, else food or water 50/50, or any supply
        if none does); other slots are random. ``shuffle`` permutes the slots afterwards.
        """
        sampler, m = self.sampler, len(templates)
        u = sampler.uniforms(rng, m)
        pick = rng.random(m)
        type_id = sampler.types(u, self._rows[templates], self._num_rows[templates])
        grow = self._grow[templates]
        if type_id.shape[1] > 1 and grow.any():
            allowed = self._supplies[templates] & self._grows[type_id[:, 0]]
            allowed |= ~allowed.any(axis=1, keepdims=True)
            counts = allowed.sum(axis=1)
            nth = (pick * counts).astype(np.int64)
            supply = np.argmax(np.cumsum(allowed, axis=1) > nth[:, None], axis=1)
            type_id[:, 1] = np.where(grow, self.supply_ids[supply], type_id[:, 1])
        scene = sampler.build(rng, type_id, self._colors[templates], u)
        if shuffle:
            scene = scene.permute_slots(np.argsort(rng.random((m, scene.num_objects)), axis=1))
        return scene

    def organise_goals(
        self, rng: np.random.Generator, goals: Sequence[str | None], shuffle: bool = False
    ) -> SceneBatch:
        """Scenes organised for goal strings (any words; ``None`` gives a random scene)."""
        return self.organise(rng, self.templates(goals), shuffle)

    # ----------------------------------------------------------------------------------------------- descriptions
    def symbol_keys(
        self, scene: SceneBatch, agent_pos: np.ndarray, held: np.ndarray, size: np.ndarray, contacts: np.ndarray
    ) -> np.ndarray:
        """(M, 2 + 2K) int keys of outcomes: zone code, held (type, color) id, grown ids, attempted ids (-1 = none).

        ``scene`` holds the M arenas' initial state; ``size`` (M, K) and ``contacts`` (M, K, K) are the final ones.
        """
        tc = scene.type_id * self.num_colors + scene.color_id
        held_tc = np.where(held >= 0, np.take_along_axis(tc, np.maximum(held, 0)[:, None], axis=1)[:, 0], -1)
        grown = size - scene.size > GROWTH_EPSILON
        supply = self._is_supply[scene.type_id]
        touched = (contacts & supply[:, :, None]).any(axis=1)  # object j touches some supply i
        attempted = touched & ~self._is_growable[scene.type_id]
        return np.column_stack(
            [self.zones.codes(agent_pos), held_tc, np.where(grown, tc, -1), np.where(attempted, tc, -1)]
        )

    def describe_keys(self, keys: np.ndarray) -> list[DescriptionLists]:
        """Descriptions ``{"train", "test", "extra"}`` (fresh sorted lists) of outcome keys from ``symbol_keys``."""
        cache, out = self._descriptions, []
        for key in map(tuple, keys.tolist()):
            found = cache.get(key)
            if found is None:
                found = cache[key] = self._describe_key(key)
            out.append({"train": list(found[0]), "test": list(found[1]), "extra": list(found[2])})
        return out

    def describe(
        self, scene: SceneBatch, agent_pos: np.ndarray, held: np.ndarray, size: np.ndarray, contacts: np.ndarray
    ) -> list[DescriptionLists]:
        """Descriptions of M final states (see ``symbol_keys`` for the arguments)."""
        return self.describe_keys(self.symbol_keys(scene, agent_pos, held, size, contacts))

    def _describe_key(self, key: tuple[int, ...]) -> tuple[tuple[str, ...], ...]:
        k = (len(key) - 2) // 2
        symbols = lambda ids: tuple(self._symbol(i) for i in ids if i >= 0)  # noqa: E731
        said = describe_symbols(
            self.zones.names_by_code[key[0]], symbols(key[1:2]), symbols(key[2 : 2 + k]), symbols(key[2 + k :]),
            self.vocabulary, self.split,
        )
        lists = said.as_lists()
        return tuple(tuple(lists[name]) for name in ("train", "test", "extra"))

    def _symbol(self, tc: int) -> tuple[str, str]:
        return self.vocabulary.types_sorted[tc // self.num_colors], self.vocabulary.colors[tc % self.num_colors]

    def outcome(
        self, scene: SceneBatch, arena: int, agent_pos: np.ndarray, held: np.ndarray, size: np.ndarray,
        contacts: np.ndarray,
    ) -> Outcome:
        """The grammar's symbolic :class:`Outcome` of one arena (arrays indexed by arena, as in the backend)."""
        vocab, k = self.vocabulary, scene.num_objects
        objects = tuple(
            ObjectOutcome(
                type=vocab.types_sorted[int(scene.type_id[arena, i])],
                color=vocab.colors[int(scene.color_id[arena, i])],
                initial_size=float(scene.size[arena, i]), final_size=float(size[arena, i]), held=int(held[arena]) == i,
            )
            for i in range(k)
        )
        pairs = frozenset((i, j) for i in range(k) for j in range(i + 1, k) if contacts[arena, i, j])
        return Outcome(objects, (float(agent_pos[arena, 0]), float(agent_pos[arena, 1])), pairs)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_descriptions"] = {}  # a cache: not worth pickling
        return state
