"""Training recordings: scalars per epoch, sampled episodes, attention vectors, goal-embedding maps.

Everything takes plain numpy arrays and strings, so the training loop calls it without this module knowing the
agent's classes. Entities:

- ``train/<group>/<name>``: Scalars per epoch. Metric keys are ``"group/name"`` (or nested dicts); the groups the
  default layout shows are ``sr`` (success rate per generalization type), ``reward_f1``, ``interactions``, ``goals``
  (known / imagined counts) and ``loss``; other keys go under ``train/other``.
- ``episodes`` of sampled epochs: the :mod:`~imagine_phys.viz.recorder` layout, with an extra ``epoch`` timeline.
- ``attention/alpha/<goal>``, ``attention/beta/<goal>``: BarCharts of α_g (reward) and β_g (policy) per epoch.
- ``embeddings/by_predicate|by_color|by_category``: a 2D t-SNE of goal embeddings, one point per goal labelled with
  the goal, colored by its predicate, color word or object category.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.experiments.tsne import tsne
from imagine_phys.viz.blueprint import training_blueprint
from imagine_phys.viz.episode import EpisodeMeta, StateTrace
from imagine_phys.viz.recorder import FLUSH_STEPS, EpisodeRecorder
from imagine_phys.viz.sources import compact_states
from imagine_phys.viz.wrappers import open_recording

#: Metric groups with a panel of their own in the training layout.
METRIC_GROUPS = ("sr", "reward_f1", "interactions", "goals", "loss")
#: Qualitative colors for groups (RGB, uint8).
GROUP_COLORS = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75], [227, 119, 194],
     [127, 127, 127], [188, 189, 34], [23, 190, 207]], dtype=np.uint8,
)
#: Labels drawn on the map only below this many goals (the viewer shows them on hover otherwise).
MAX_SHOWN_LABELS = 40


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """``{"sr": {"train": 0.9}, "loss/critic": 1.2}`` → ``{"sr/train": 0.9, "loss/critic": 1.2}`` (numbers only)."""
    flat: dict[str, float] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten_metrics(value, f"{name}/"))
        elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
            flat[name] = float(value)
    return flat


#: Flat metric names of the training loop's rows (``sr_test``, ``ic_train``, ``critic_loss``…) → (group, name).
FLAT_RULES: tuple[tuple[str, str], ...] = (
    ("sr_", "sr"), ("ic_", "interactions"), ("known", "goals"), ("imagined", "goals"), ("imagination_", "goals"),
)
#: Row keys that are timelines, not metrics.
TIME_KEYS = ("epoch", "episodes")


def metric_group(key: str) -> tuple[str, list[str]]:
    """(group, name parts) of a metric key: ``group/name`` paths, or the loop's flat names by prefix."""
    parts = [p for p in key.split("/") if p]
    if len(parts) > 1 and parts[0] in METRIC_GROUPS:
        return parts[0], parts[1:]
    if len(parts) == 1:
        name = parts[0]
        if name == "reward_f1":
            return "reward_f1", ["f1"]
        if name.endswith("_loss"):
            return "loss", [name.removesuffix("_loss")]
        for prefix, group in FLAT_RULES:
            if name.startswith(prefix):
                rest = name if group == "goals" else name.removeprefix(prefix)
                return group, [rest]
    return "other", parts


def metric_entity(key: str) -> str:
    """Entity path of a metric key: ``train/<group>/<name>`` (``train/other/<key>`` for unknown groups)."""
    group, rest = metric_group(key)
    return "/".join(["train", group, *(rr.escape_entity_path_part(p) for p in rest)])


def goal_groups(goal: str, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> dict[str, str]:
    """Predicate, color word and object category of a goal string (``Go`` goals have category ``zone``)."""
    words = goal.split()
    predicate = words[0] if words else "?"
    color = next((w for w in words if w in vocabulary.colors), "no color")
    if predicate == "Go":
        category = "zone"
    else:
        names = [w for w in words[1:] if w in vocabulary.names]
        if not names:
            category = "thing"
        elif names[-1] in vocabulary.category_of:
            category = vocabulary.category_of[names[-1]]
        else:
            category = names[-1]
    return {"predicate": predicate, "color": color, "category": category}


class TrainingRecorder:
    """One ``.rrd`` file for a training run (the ``--record`` flag of ``train``).

    Args:
        path: the file to write.
        every: :meth:`should_record` is true after the first epoch and after epochs K, 2K, … (epochs count those
            completed, from 1), so that even a short run has sampled episodes.
        num_objects: K, objects per scene.
    """

    def __init__(
        self, path: str | Path, *, every: int = 10, num_objects: int = 3, recording_id: str | None = None,
        vocabulary: Vocabulary = DEFAULT_VOCABULARY, flush_steps: int = FLUSH_STEPS,
    ) -> None:
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self.path = Path(path)
        self.every = every
        self.vocabulary = vocabulary
        self.recording = open_recording(path, recording_id=recording_id, blueprint=training_blueprint())
        self.episodes = EpisodeRecorder(
            self.recording, num_objects=num_objects, timelines=("epoch",), flush_steps=flush_steps,
            vocabulary=vocabulary,
        )
        self._closed = False
        self._classes_logged = False

    def __enter__(self) -> TrainingRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def should_record(self, epoch: int) -> bool:
        """Whether ``epoch`` (epochs completed) is one whose episodes are sampled into the recording."""
        return epoch == 1 or epoch % self.every == 0

    def _at(self, epoch: int, episodes: int | None = None) -> None:
        self.recording.set_time("epoch", sequence=int(epoch))
        if episodes is not None:
            self.recording.set_time("episodes", sequence=int(episodes))

    def log_epoch(self, epoch: int, metrics: Mapping[str, Any], *, episodes: int | None = None) -> None:
        """Scalars of one epoch (see :func:`metric_entity` for the entity of each key); ``episodes`` adds a
        timeline of episodes played so far. Sampled episodes buffered so far are sent too: an interrupted run
        keeps what it recorded up to its last epoch."""
        self._at(epoch, episodes)
        for key, value in flatten_metrics(metrics).items():
            if key not in TIME_KEYS:
                self.recording.log(metric_entity(key), rr.Scalars(value))
        self.episodes.flush()

    def log_episode(
        self,
        epoch: int,
        meta: EpisodeMeta,
        observations: np.ndarray,
        *,
        rewards: np.ndarray | None = None,
        descriptions: Any = None,
        object_rewards: np.ndarray | None = None,
        or_output: np.ndarray | None = None,
        contacts: np.ndarray | None = None,
    ) -> None:
        """One sampled episode from its observations (R, 240), reset observation first; ``rewards`` (R,) with NaN
        for the reset row (or (R − 1,) for the steps), learned outputs (R, K) / (R,) optional."""
        obs = np.asarray(observations)
        if rewards is not None and len(rewards) == len(obs) - 1:
            rewards = np.concatenate([[np.nan], np.asarray(rewards, dtype=np.float64)])
        trace = StateTrace(
            compact_states(obs, self.episodes.num_objects, len(self.vocabulary.types_sorted)),
            rewards=None if rewards is None else np.asarray(rewards, dtype=np.float64),
            object_rewards=object_rewards, or_output=or_output, contacts=contacts,
        )
        times = dict(meta.times)
        times["epoch"] = int(epoch)
        self.episodes.begin(EpisodeMeta(meta.goal, meta.types, meta.colors, meta.rgb, meta.step_duration, times))
        self.episodes.add_trace(trace)
        self.episodes.end(descriptions)

    def log_attention(self, epoch: int, goal: str, vector: np.ndarray, kind: str = "alpha") -> None:
        """An attention vector (α_g of the reward, β_g of the policy) as a bar chart, one entity per goal."""
        if kind not in ("alpha", "beta"):
            raise ValueError(f"kind must be 'alpha' or 'beta', got {kind!r}")
        self._at(epoch)
        values = np.asarray(vector, dtype=np.float64).reshape(-1)
        self.recording.log(f"attention/{kind}/{rr.escape_entity_path_part(goal)}", rr.BarChart(values))

    def log_embeddings(
        self, epoch: int, goals: Sequence[str], embeddings: np.ndarray | None = None, *,
        points: np.ndarray | None = None, seed: int = 0, perplexity: float = 15.0,
    ) -> np.ndarray:
        """Goal embeddings (G, D) mapped to 2D with t-SNE (or ``points`` (G, 2) given), three colorings; returns
        the 2D points."""
        if points is None:
            if embeddings is None:
                raise ValueError("give embeddings or points")
            points = tsne(np.asarray(embeddings, dtype=np.float64), perplexity=perplexity, seed=seed)
        points = np.asarray(points, dtype=np.float32)
        if len(points) != len(goals):
            raise ValueError(f"{len(goals)} goals but {len(points)} points")
        self._at(epoch)
        groups = [goal_groups(g, self.vocabulary) for g in goals]
        for field, classes in self._classes().items():
            entity = f"embeddings/by_{field}"
            if not self._classes_logged:
                infos = [rr.AnnotationInfo(id=i, label=c, color=tuple(int(x) for x in GROUP_COLORS[i % 10]))
                         for i, c in enumerate(classes)]
                self.recording.log(entity, rr.AnnotationContext(infos), static=True)
            index = {c: i for i, c in enumerate(classes)}
            class_ids = np.array([index.get(g[field], index["other"]) for g in groups], dtype=np.uint16)
            self.recording.log(
                f"{entity}/goals",
                rr.Points2D(points, class_ids=class_ids, labels=list(goals), radii=0.01 * float(np.ptp(points) or 1),
                            show_labels=len(goals) <= MAX_SHOWN_LABELS),
            )
        self._classes_logged = True
        return points

    def _classes(self) -> dict[str, list[str]]:
        """Fixed class lists per coloring (stable ids across epochs)."""
        vocab = self.vocabulary
        return {
            "predicate": [*vocab.predicates, "other"],
            "color": [*vocab.colors, "no color", "other"],
            "category": [*vocab.categories, "zone", "thing", "other"],
        }

    def close(self) -> None:
        """Send the buffered episodes and close the file."""
        if self._closed:
            return
        self._closed = True
        self.episodes.close()
        self.recording.flush()
        self.recording.disconnect()
