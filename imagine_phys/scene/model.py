"""The scene model both backends share (docs/playground.md, Scene sampling): objects, batched scene arrays, procedural
sampling, RGB colors.

A scene is K objects per arena in slot order. Types are stored as indices into ``vocabulary.types_sorted`` (the
observation's alphabetical one-hot order) and colors as indices into ``vocabulary.colors``. Every random draw comes
from one ``numpy.random.Generator`` in a fixed order, so a seed fixes the scene.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.scene.arena import ARENA_HALF_WIDTH
from imagine_phys.scene.kinds import kind_of

#: RGB boxes (low, high) per color and shade (docs/playground.md, Colours); the color name is the box's dominant
#: channel.
RGB_BOXES: dict[str, dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]]] = {
    "red": {"light": ((0.9, 0.4, 0.35), (1.0, 0.6, 0.65)), "dark": ((0.5, 0.0, 0.0), (0.7, 0.1, 0.1))},
    "blue": {"light": ((0.3, 0.7, 0.9), (0.5, 0.8, 1.0)), "dark": ((0.0, 0.0, 0.8), (0.2, 0.2, 0.9))},
    "green": {"light": ((0.4, 0.8, 0.4), (0.6, 1.0, 0.5)), "dark": ((0.0, 0.4, 0.0), (0.1, 0.6, 0.1))},
}
SHADES: tuple[str, ...] = ("light", "dark")
#: Light red's blue channel is its green channel plus U(-j, j) (the original's pinkish reds).
RED_LIGHT_BLUE_JITTER = 0.05
#: Largest diameter a scene may set (keeps every observation value within observation.OBS_BOUND).
MAX_SIZE = 1.0
#: Columns of the per-object uniform draws (``SceneSampler.uniforms``).
U_ROW, U_TYPE, U_COLOR, U_SHADE = 0, 1, 2, 3
U_RGB = slice(4, 7)
U_JITTER, U_SIZE = 7, 8
UNIFORMS_PER_OBJECT = 9
SCENE_KEYS: tuple[str, ...] = ("type", "rgb", "size", "position")


@dataclass(frozen=True)
class SceneConfig:
    """Procedural scene parameters (docs/playground.md, Scene sampling)."""

    num_objects: int = 3  # objects per scene
    size_low: float = 0.2  # object diameters are U(size_low, size_high)
    size_high: float = 0.3
    position_bound: float = 1.0  # object centres are U(-b, b)^2
    min_object_distance: float = 0.3  # rejection sampling: all object centres at least this far apart
    agent_clearance: float = 0.0  # object centres at least this far from the agent start (0, 0); 0 = the original


@dataclass(frozen=True)
class SceneObject:
    """One object as a person would describe it."""

    type: str
    color: str
    rgb: tuple[float, float, float]
    size: float
    position: tuple[float, float]
    held: bool = False


@dataclass
class SceneBatch:
    """Objects of N arenas × K slots at the start of their episodes (the initial sizes the social partner compares)."""

    type_id: np.ndarray  # (N, K) int64, index in vocabulary.types_sorted
    color_id: np.ndarray  # (N, K) int64, index in vocabulary.colors
    rgb: np.ndarray  # (N, K, 3) float64
    size: np.ndarray  # (N, K) float64 initial diameters
    position: np.ndarray  # (N, K, 2) float64 initial centres
    kind: np.ndarray  # (N, K) int64 Kind codes (what grows with what)

    @classmethod
    def empty(cls, num_arenas: int, num_objects: int) -> SceneBatch:
        """Zeroed arrays for N arenas (filled by ``assign`` at reset)."""
        n, k = num_arenas, num_objects
        ints = lambda: np.zeros((n, k), dtype=np.int64)  # noqa: E731
        return cls(ints(), ints(), np.zeros((n, k, 3)), np.zeros((n, k)), np.zeros((n, k, 2)), ints())

    @property
    def num_arenas(self) -> int:
        return self.type_id.shape[0]

    @property
    def num_objects(self) -> int:
        return self.type_id.shape[1]

    def assign(self, ids: np.ndarray, other: SceneBatch) -> None:
        """Write ``other``'s arenas (M rows) into rows ``ids`` (M,)."""
        for name in ("type_id", "color_id", "rgb", "size", "position", "kind"):
            getattr(self, name)[ids] = getattr(other, name)

    def take(self, ids: np.ndarray | Sequence[int]) -> SceneBatch:
        """A copy of arenas ``ids``."""
        ids = np.asarray(ids)
        return SceneBatch(*(getattr(self, n)[ids].copy() for n in ("type_id", "color_id", "rgb", "size", "position",
                                                                    "kind")))

    def permute_slots(self, order: np.ndarray) -> SceneBatch:
        """The same scenes with slots reordered: ``order`` (N, K) gives each new slot's old slot."""
        t = lambda a: np.take_along_axis(a, order.reshape(order.shape + (1,) * (a.ndim - 2)), axis=1)  # noqa: E731
        return SceneBatch(t(self.type_id), t(self.color_id), t(self.rgb), t(self.size), t(self.position),
                          t(self.kind))

    def objects(self, arena: int, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> tuple[SceneObject, ...]:
        """Arena ``arena``'s objects as :class:`SceneObject` values (initial state)."""
        return tuple(
            SceneObject(
                type=vocabulary.types_sorted[int(self.type_id[arena, k])],
                color=vocabulary.colors[int(self.color_id[arena, k])],
                rgb=tuple(float(v) for v in self.rgb[arena, k]),  # type: ignore[arg-type]
                size=float(self.size[arena, k]),
                position=(float(self.position[arena, k, 0]), float(self.position[arena, k, 1])),
            )
            for k in range(self.num_objects)
        )


def dominant_channel_colors(vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> tuple[str, str, str]:
    """Color name of each RGB channel: the color whose boxes that channel dominates (R, G, B)."""
    by_channel: dict[int, str] = {}
    for color in vocabulary.colors:
        for lo, hi in RGB_BOXES[color].values():
            channel = int(np.argmax(np.add(lo, hi)))
            if by_channel.setdefault(channel, color) != color:
                raise ValueError(f"RGB boxes of {by_channel[channel]} and {color} share a dominant channel")
    return tuple(by_channel[c] for c in range(3))  # type: ignore[return-value]


def color_ids_of_rgb(rgb: np.ndarray, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> np.ndarray:
    """Color ids (index in ``vocabulary.colors``) of RGB values (..., 3): the name of the strictly largest channel."""
    rgb = np.asarray(rgb, dtype=np.float64)
    ordered = np.sort(rgb, axis=-1)
    if np.any(ordered[..., 2] <= ordered[..., 1]):
        raise ValueError(f"no single dominant channel in RGB {rgb.tolist()}: the color name is ambiguous")
    channel_color = np.array([vocabulary.colors.index(c) for c in dominant_channel_colors(vocabulary)])
    return channel_color[np.argmax(rgb, axis=-1)]


class SceneSampler:
    """Procedural scenes (docs/playground.md, Scene sampling) as array operations over many arenas at once.

    Types are drawn through *rows*: rows ``0..C-1`` are the category keys of ``vocabulary.categories`` (living_thing
    is its own key), row ``C + t`` is the single type ``t``. A slot draws a row uniformly from its candidate rows,
    then a type uniformly within the row.
    """

    def __init__(self, vocabulary: Vocabulary = DEFAULT_VOCABULARY, config: SceneConfig = SceneConfig()) -> None:
        self.vocabulary, self.config = vocabulary, config
        types = vocabulary.types_sorted
        rows = [[types.index(t) for t in vocabulary.types_of(c)] for c in vocabulary.categories]
        rows += [[t] for t in range(len(types))]
        width = max(len(r) for r in rows)
        self.row_types = np.array([r + [r[0]] * (width - len(r)) for r in rows], dtype=np.int64)
        self.row_len = np.array([len(r) for r in rows], dtype=np.int64)
        self.num_categories = len(vocabulary.categories)
        self.kind_of_type = np.array([int(kind_of(t, vocabulary)) for t in types], dtype=np.int64)
        lows = [[RGB_BOXES[c][s][0] for s in SHADES] for c in vocabulary.colors]
        highs = [[RGB_BOXES[c][s][1] for s in SHADES] for c in vocabulary.colors]
        self.rgb_low = np.array(lows)  # (colors, shades, 3)
        self.rgb_span = np.array(highs) - self.rgb_low
        self._pair_i, self._pair_j = np.triu_indices(config.num_objects, 1)
        red = "red" in vocabulary.colors
        self._red_light = (vocabulary.colors.index("red"), SHADES.index("light")) if red else None

    def type_row(self, object_type: str) -> int:
        """The row that always draws ``object_type``."""
        return self.num_categories + self.vocabulary.types_sorted.index(object_type)

    def category_row(self, category: str) -> int:
        """The row that draws uniformly within ``category``."""
        return self.vocabulary.categories.index(category)

    def uniforms(self, rng: np.random.Generator, num_arenas: int) -> np.ndarray:
        """The uniform draws of ``num_arenas`` scenes, (M, K, UNIFORMS_PER_OBJECT), in one call (see ``U_*``)."""
        return rng.random((num_arenas, self.config.num_objects, UNIFORMS_PER_OBJECT))

    def types(self, u: np.ndarray, first_rows: np.ndarray | None = None, first_num_rows: np.ndarray | None = None
              ) -> np.ndarray:
        """Type ids (M, K): each slot draws a category key uniformly, then a type uniformly within it; slot 0 draws
        its row among ``first_rows[m, :first_num_rows[m]]`` instead when given. ``floor(u * n) < n`` for u < 1."""
        row = (u[..., U_ROW] * self.num_categories).astype(np.int64)
        if first_rows is not None and first_num_rows is not None:
            pick = (u[:, 0, U_ROW] * first_num_rows).astype(np.int64)
            row[:, 0] = first_rows[np.arange(len(pick)), pick]
        within = (u[..., U_TYPE] * self.row_len[row]).astype(np.int64)
        return self.row_types[row, within]

    def random_types(self, rng: np.random.Generator, num_arenas: int) -> np.ndarray:
        """Type ids (M, K) of random objects: category key uniform, then type uniform within it."""
        return self.types(self.uniforms(rng, num_arenas))

    def build(self, rng: np.random.Generator, type_id: np.ndarray, color_id: np.ndarray, u: np.ndarray
              ) -> SceneBatch:
        """Complete scenes of these types from the draws ``u`` of ``uniforms``; ``color_id`` < 0 draws the color.
        Colors, RGB (a 50/50 shade, uniform in its box; light red: B = G + U(-j, j)) and sizes come from ``u``,
        positions from ``rng`` (rejection sampling)."""
        m, k = type_id.shape
        colors = np.where(color_id < 0, (u[..., U_COLOR] * len(self.vocabulary.colors)).astype(np.int64), color_id)
        shade = (u[..., U_SHADE] * len(SHADES)).astype(np.int64)
        rgb = self.rgb_low[colors, shade] + u[..., U_RGB] * self.rgb_span[colors, shade]
        if self._red_light is not None:
            red_light = (colors == self._red_light[0]) & (shade == self._red_light[1])
            jitter = (2.0 * u[..., U_JITTER] - 1.0) * RED_LIGHT_BLUE_JITTER
            rgb[..., 2] = np.where(red_light, rgb[..., 1] + jitter, rgb[..., 2])
        cfg = self.config
        size = cfg.size_low + u[..., U_SIZE] * (cfg.size_high - cfg.size_low)
        position = self.sample_positions(rng, m, k)
        return SceneBatch(type_id.astype(np.int64), colors, rgb, size, position, self.kind_of_type[type_id])

    def sample_positions(self, rng: np.random.Generator, num_arenas: int, num_objects: int) -> np.ndarray:
        """Object centres (N, K, 2) uniform in the square, whole arenas rejection-sampled until well separated."""
        cfg = self.config
        position = rng.uniform(-cfg.position_bound, cfg.position_bound, size=(num_arenas, num_objects, 2))
        bad = self._too_close(position)
        for _ in range(10_000):
            if not bad.any():
                return position
            ids = np.flatnonzero(bad)
            position[ids] = rng.uniform(-cfg.position_bound, cfg.position_bound, size=(len(ids), num_objects, 2))
            bad[ids] = self._too_close(position[ids])
        raise RuntimeError(f"could not place {num_objects} objects {cfg.min_object_distance} apart: {cfg}")

    def _too_close(self, position: np.ndarray) -> np.ndarray:
        cfg = self.config
        diff = position[:, self._pair_i] - position[:, self._pair_j]
        bad = (np.einsum("npc,npc->np", diff, diff) < cfg.min_object_distance**2).any(axis=1)
        if cfg.agent_clearance > 0:
            bad |= (np.einsum("nkc,nkc->nk", position, position) < cfg.agent_clearance**2).any(axis=1)
        return bad


def _numbers(value: Any, count: int, where: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
        array = array.reshape(1) if count == 1 and array.ndim == 0 else array
    except (TypeError, ValueError):
        array = np.array([np.nan])
    if isinstance(value, (str, bytes)) or array.shape != (count,) or not np.isfinite(array).all():
        raise ValueError(f"{where}: expected {count} finite number{'s' * (count > 1)}, got {value!r}")
    return array


def scene_from_dicts(
    objects: Sequence[Mapping[str, Any]], num_objects: int, vocabulary: Vocabulary = DEFAULT_VOCABULARY
) -> SceneBatch:
    """A one-arena scene set exactly from ``[{"type", "rgb", "size", "position"}, ...]`` (the ``scene`` reset option).

    The color name comes from the RGB; an optional ``"color"`` key must agree with it. Errors name the bad field,
    e.g. ``scene[1].rgb``.
    """
    if isinstance(objects, (str, Mapping)) or not isinstance(objects, Sequence) or len(objects) != num_objects:
        raise ValueError(f"scene: expected a list of {num_objects} objects, got {objects!r}")
    types, colors, rgbs, sizes, positions = [], [], [], [], []
    for i, obj in enumerate(objects):
        where = f"scene[{i}]"
        if not isinstance(obj, Mapping):
            raise ValueError(f"{where}: expected a dict with keys {', '.join(SCENE_KEYS)}, got {obj!r}")
        unknown = sorted(set(obj) - {*SCENE_KEYS, "color"})
        missing = [k for k in SCENE_KEYS if k not in obj]
        if unknown or missing:
            raise ValueError(f"{where}: unknown keys {unknown}, missing keys {missing} (keys: {', '.join(SCENE_KEYS)})")
        if obj["type"] not in vocabulary.types_sorted:
            raise ValueError(f"{where}.type: unknown type {obj['type']!r}; types are {', '.join(vocabulary.types)}")
        rgb = _numbers(obj["rgb"], 3, f"{where}.rgb")
        if (rgb < 0).any() or (rgb > 1).any():
            raise ValueError(f"{where}.rgb: values must lie in [0, 1], got {obj['rgb']!r}")
        try:
            color = int(color_ids_of_rgb(rgb, vocabulary))
        except ValueError as error:
            raise ValueError(f"{where}.rgb: {error}") from None
        if "color" in obj and obj["color"] != vocabulary.colors[color]:
            raise ValueError(f"{where}.color: {obj['color']!r} disagrees with its rgb ({vocabulary.colors[color]})")
        size = _numbers(obj["size"], 1, f"{where}.size")[0]
        if not 0 < size <= MAX_SIZE:
            raise ValueError(f"{where}.size: a diameter in (0, {MAX_SIZE}], got {obj['size']!r}")
        position = _numbers(obj["position"], 2, f"{where}.position")
        if (np.abs(position) > ARENA_HALF_WIDTH).any():
            raise ValueError(f"{where}.position: must lie in [-{ARENA_HALF_WIDTH}, {ARENA_HALF_WIDTH}]^2, got "
                             f"{obj['position']!r}")
        types.append(vocabulary.types_sorted.index(obj["type"]))
        colors.append(color)
        rgbs.append(rgb)
        sizes.append(size)
        positions.append(position)
    type_id = np.array([types], dtype=np.int64)
    kinds = np.array([[int(kind_of(vocabulary.types_sorted[t], vocabulary)) for t in types]], dtype=np.int64)
    return SceneBatch(type_id, np.array([colors], dtype=np.int64), np.array([rgbs]), np.array([sizes]),
                      np.array([positions]), kinds)


def scene_to_dicts(scene: SceneBatch, arena: int, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> list[dict[str, Any]]:
    """Arena ``arena``'s scene in the ``scene`` reset-option format (round-trips through :func:`scene_from_dicts`)."""
    return [
        {"type": o.type, "rgb": list(o.rgb), "size": o.size, "position": list(o.position)}
        for o in scene.objects(arena, vocabulary)
    ]
