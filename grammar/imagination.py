"""Goal imagination (docs/language.md, Goal imagination): the Construction Grammar Heuristic (paper Algorithm 2) and its
four variants.

Known goals are processed in *discovery order*: each :meth:`GoalImaginer.update` appends the goals it has not seen
yet, sorted among themselves, after the earlier ones. The CGH state after a sequence of updates is therefore exactly
Algorithm 2 run from scratch over that concatenation, so the imagined set depends only on the sequence of known
sets handed in — never on hash order or on the order inside one update.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import NamedTuple

from grammar.split import make_split

#: The empty token that pads the shorter sentence when two sentences are compared.
PAD = ""
#: How many random sentences are drawn before giving up on finding a new one (only reachable with a tiny vocabulary).
MAX_RANDOM_TRIES = 1000

Sentence = tuple[str, ...]


class Method(str, Enum):
    """Goal imagination mechanisms: CGH and the paper's four variants (docs/language.md, Variants)."""

    CGH = "cgh"
    LOW_COVERAGE = "low_coverage"
    LOW_PRECISION = "low_precision"
    ORACLE = "oracle"
    RANDOM = "random"

    def __str__(self) -> str:
        return self.value


METHODS: tuple[str, ...] = tuple(m.value for m in Method)


def tokens(goal: str) -> Sentence:
    """A goal string as the token list CGH works on (case kept: ``Grasp`` and ``grasp`` are different words)."""
    return tuple(goal.split())


def edit_distance(a: Sequence[str], b: Sequence[str]) -> int:
    """Number of positions whose tokens differ once the shorter sentence is padded with empty tokens."""
    n = max(len(a), len(b))
    return sum(1 for i in range(n) if _at(a, i) != _at(b, i))


def _at(sentence: Sequence[str], i: int) -> str:
    return sentence[i] if i < len(sentence) else PAD


def differing_words(a: Sequence[str], b: Sequence[str]) -> tuple[str, str]:
    """The two tokens at the single position where two sentences at distance 1 differ (either may be padding)."""
    diffs = [(_at(a, i), _at(b, i)) for i in range(max(len(a), len(b))) if _at(a, i) != _at(b, i)]
    if len(diffs) != 1:
        raise ValueError(f"sentences {a!r} and {b!r} are at distance {len(diffs)}, not 1")
    return diffs[0]


def merge_equivalence(sets: Sequence[frozenset[str]], w1: str, w2: str) -> list[frozenset[str]]:
    """Merge ``{w1, w2}`` with every set containing either word: a true union, so the sets stay disjoint."""
    merged = {w1, w2}
    kept = []
    for eq_set in sets:
        if w1 in eq_set or w2 in eq_set:
            merged |= eq_set
        else:
            kept.append(eq_set)
    return [*kept, frozenset(merged)]


@dataclass
class ConstructionGrammar:
    """CGH state: known sentences in processing order, templates, and disjoint word-equivalence sets."""

    known: list[str] = field(default_factory=list)
    templates: list[Sentence] = field(default_factory=list)
    equivalences: list[frozenset[str]] = field(default_factory=list)
    _known_set: set[str] = field(default_factory=set, repr=False)

    def add(self, goal: str) -> None:
        """Process one known sentence (Algorithm 2, lines 6–19): learn equivalences, maybe make it a template."""
        if goal in self._known_set:
            return
        self.known.append(goal)
        self._known_set.add(goal)
        sentence = tokens(goal)
        is_template = True
        for template in self.templates:
            distance = edit_distance(sentence, template)
            if distance < 2:
                is_template = False
            if distance == 1:
                w1, w2 = differing_words(sentence, template)
                if PAD not in (w1, w2):
                    self.equivalences = merge_equivalence(self.equivalences, w1, w2)
        if is_template:
            self.templates.append(sentence)

    def equivalent_words(self, word: str) -> tuple[str, ...]:
        """The other words of ``word``'s equivalence set, sorted (empty if it has none)."""
        for eq_set in self.equivalences:
            if word in eq_set:
                return tuple(sorted(eq_set - {word}))
        return ()

    def generate(self) -> tuple[str, ...]:
        """Imagined goals (lines 20–28): one-word substitutions of templates with distinct words, not known."""
        out: dict[str, None] = {}
        for template in self.templates:
            for i, word in enumerate(template):
                for other in self.equivalent_words(word):
                    candidate = (*template[:i], other, *template[i + 1 :])
                    text = " ".join(candidate)
                    if len(set(candidate)) == len(candidate) and text not in self._known_set:
                        out[text] = None
        return tuple(out)

    def is_known(self, goal: str) -> bool:
        return goal in self._known_set


def imagine_cgh(known: Iterable[str]) -> tuple[str, ...]:
    """CGH on a known set, processed in sorted order: the same set always gives the same imagined goals."""
    grammar = ConstructionGrammar()
    for goal in sorted(set(known)):
        grammar.add(goal)
    return grammar.generate()


class Quality(NamedTuple):
    """Coverage (|I ∩ G_test| / |G_test|) and precision (|I ∩ G_test| / |I|) of an imagined set."""

    coverage: float
    precision: float


def coverage_precision(imagined: Iterable[str], test_goals: Iterable[str]) -> Quality:
    """Coverage and precision of imagined goals against the test goals (0.0 for an empty denominator)."""
    imagined_set, test_set = set(imagined), set(test_goals)
    hits = len(imagined_set & test_set)
    return Quality(hits / len(test_set) if test_set else 0.0, hits / len(imagined_set) if imagined_set else 0.0)


class GoalImaginer:
    """Imagines goals from a growing known set with CGH or one of its variants, all at CGH's pace and seeded.

    Call :meth:`update` once at the onset of imagination and again whenever the known set grows. Every variant
    looks at each *new* CGH goal once, in CGH's (deterministic) order:

    - ``cgh``: keeps it.
    - ``low_coverage``: keeps a random half of the test goals and a random half of the others. Within each class,
      consecutive new goals are paired and one of each pair is kept at random, so at all times the kept count is
      within one of half of CGH's; each decision is made once and never revised.
    - ``low_precision``: keeps it and, if it is not a test goal, adds one random sentence of known words (length
      drawn from the known sentences' lengths, distinct words, not known, not a test goal, not a CGH goal so far;
      if CGH later imagines one of those sentences, another random sentence is drawn to keep the count).
    - ``oracle``: keeps it only if it is a test goal; once CGH has produced every test goal CGH imagines from the
      full train set (or every train goal is known), adds the remaining test goals in test-set order.
    - ``random``: replaces it by a random sentence (as above, but only required to be new and not known).

    Imagined goals that become known are filtered out of :attr:`imagined`, as in Algorithm 2.
    """

    def __init__(
        self,
        method: Method | str = Method.CGH,
        *,
        seed: int = 0,
        test_goals: Sequence[str] | None = None,
        train_goals: Sequence[str] | None = None,
    ) -> None:
        self.method = Method(method)
        self.grammar = ConstructionGrammar()
        if test_goals is None or train_goals is None:
            split = make_split()
            test_goals = split.test if test_goals is None else test_goals
            train_goals = split.train if train_goals is None else train_goals
        self.test_goals: tuple[str, ...] = tuple(test_goals)
        self.train_goals: tuple[str, ...] = tuple(train_goals)
        self._test_set = frozenset(self.test_goals)
        self._rng = random.Random(seed)
        self._cgh_seen: dict[str, None] = {}
        self._output: dict[str, None] = {}
        self._first_of_pair: dict[bool, bool | None] = {True: None, False: None}
        self._oracle_target: frozenset[str] | None = None
        self._oracle_completed = False

    @property
    def known(self) -> tuple[str, ...]:
        """Known goals in processing order."""
        return tuple(self.grammar.known)

    @property
    def cgh_goals(self) -> tuple[str, ...]:
        """Every goal CGH has imagined so far and that is still not known, in imagination order."""
        return tuple(g for g in self._cgh_seen if not self.grammar.is_known(g))

    @property
    def history(self) -> tuple[str, ...]:
        """Every goal this method has imagined so far, including those known since, in imagination order."""
        return tuple(self._output)

    @property
    def imagined(self) -> tuple[str, ...]:
        """This method's imagined goals that are not known, in imagination order."""
        return tuple(g for g in self._output if not self.grammar.is_known(g))

    def update(self, known: Iterable[str]) -> tuple[str, ...]:
        """Add the goals of ``known`` not seen yet (sorted, after earlier ones), re-run CGH; return the imagined."""
        for goal in sorted(set(known)):
            self.grammar.add(goal)
        fresh = [g for g in self.grammar.generate() if g not in self._cgh_seen]
        self._cgh_seen.update(dict.fromkeys(fresh))  # random sentences of this update avoid all of them
        for goal in fresh:
            self._take(goal)
        if self.method is Method.ORACLE:
            self._maybe_complete_oracle()
        return self.imagined

    def quality(self) -> Quality:
        """Coverage and precision of the current imagined set against the test goals."""
        return coverage_precision(self.imagined, self.test_goals)

    def _take(self, goal: str) -> None:
        is_test = goal in self._test_set
        if self.method is Method.CGH:
            self._emit(goal)
        elif self.method is Method.LOW_COVERAGE:
            if self._keep_half(is_test):
                self._emit(goal)
        elif self.method is Method.LOW_PRECISION:
            if goal in self._output:  # an earlier random sentence: replace it, so the counts stay exact
                self._emit_random(avoid_test=True)
            self._emit(goal)
            if not is_test:
                self._emit_random(avoid_test=True)
        elif self.method is Method.ORACLE:
            if is_test:
                self._emit(goal)
        else:
            self._emit_random(avoid_test=False)

    def _emit(self, goal: str) -> None:
        self._output.setdefault(goal, None)

    def _keep_half(self, is_test: bool) -> bool:
        first = self._first_of_pair[is_test]
        if first is None:
            keep = self._rng.random() < 0.5
            self._first_of_pair[is_test] = keep
            return keep
        self._first_of_pair[is_test] = None
        return not first

    def _emit_random(self, *, avoid_test: bool) -> None:
        words = sorted({w for g in self.grammar.known for w in tokens(g)})
        if not words:
            return
        lengths = [min(len(tokens(g)), len(words)) for g in self.grammar.known]
        for _ in range(MAX_RANDOM_TRIES):
            text = " ".join(self._rng.sample(words, self._rng.choice(lengths)))
            if self.grammar.is_known(text) or text in self._output:
                continue
            if avoid_test and (text in self._test_set or text in self._cgh_seen):
                continue
            self._emit(text)
            return

    def _maybe_complete_oracle(self) -> None:
        if self._oracle_completed:
            return
        if self._oracle_target is None:
            self._oracle_target = frozenset(imagine_cgh(self.train_goals)) & self._test_set
        all_train_known = all(self.grammar.is_known(g) for g in self.train_goals)
        if all_train_known or self._oracle_target.issubset(self._cgh_seen):
            self._oracle_completed = True
            for goal in self.test_goals:
                if not self.grammar.is_known(goal):
                    self._emit(goal)
