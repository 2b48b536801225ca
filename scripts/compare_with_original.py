"""Check the kinematic backend against the authors' original Playground, step for step; prints a table, writes JSON.

    git clone https://github.com/flowersteam/Imagine /tmp/Imagine
    python scripts/compare_with_original.py --original /tmp/Imagine --seeds 0 1 2

Both are driven with the same random scenes (three objects whose types come from each kind: animal, plant, furniture,
food, water; random positions and sizes) and the same random actions (the gripper biased closed, so that grasps,
carries and growth happen often). After every step the agent position, object positions, sizes and the held slot
must be equal exactly (float64 equality, no tolerance). The original (``PlayGroundNavigationV1`` of
``src/playground_env/playgroundnavv1.py``) runs one episode at a time; all episodes of a seed run as arenas of one
``KinematicBackend``, so its batching across arenas is checked too. Steps are counted from 1 (the state after the
first action). Exit status 1 if any episode diverges, 2 if the original cannot be found.

The backend is imported as ``imagine_phys`` resolves: run with ``PYTHONPATH=<checkout>`` to check another checkout.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import json
import shlex
import sys
import types
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grammar.vocabulary import DEFAULT_VOCABULARY
from imagine_phys.scene.kinds import GROWS_WITH, IS_SUPPLY, Kind, kind_of

ORIGINAL_ENV = Path("src/playground_env/playgroundnavv1.py")
ORIGINAL_FILES = (ORIGINAL_ENV, Path("src/playground_env/objects.py"))
#: Kinds of the sampled objects and their probabilities (living things and supplies often, so growth is common).
KIND_PROBS = {Kind.ANIMAL: 0.3, Kind.PLANT: 0.2, Kind.FURNITURE: 0.1, Kind.FOOD: 0.2, Kind.WATER: 0.2}
COLORS = ("red", "green", "blue")
NUM_OBJECTS = 3
POSITION_RANGE = 0.4  # objects start in [-0.4, 0.4]², close to each other and to the agent's start
SIZE_RANGE = (0.2, 0.3)  # the original's range of sampled sizes
MOVE_PROB = 0.7  # otherwise the agent stands still (releases happen only on short moves)
GRIP_BIAS = 0.5  # added to a uniform [-1, 1] gripper action: closed on 3 steps in 4


@dataclass(frozen=True)
class Scenes:
    """Episodes' starting scenes: types as the original names them, our kinds, colors, positions, sizes."""

    types: list[list[str]]
    kinds: np.ndarray  # (E, K) int64 Kind codes
    colors: list[list[str]]
    pos: np.ndarray  # (E, K, 2)
    size: np.ndarray  # (E, K)


@dataclass(frozen=True)
class Trajectory:
    """States after each step of E episodes: index 0 is the start, index t the state after step t."""

    agent: np.ndarray  # (E, T+1, 2)
    obj_pos: np.ndarray  # (E, T+1, K, 2)
    size: np.ndarray  # (E, T+1, K)
    held: np.ndarray  # (E, T+1) held slot, -1 for none


def stub_old_dependencies() -> None:
    """Register minimal ``gym`` and ``pygame`` modules in ``sys.modules``, because the original imports both at module
    level: it targets the old gym API (``gym.Env`` as base class, ``gym.spaces.Box`` for its spaces and color ranges,
    which current gym/gymnasium releases no longer match) and pygame for its display; the dynamics use neither."""

    class Box:
        """The part of the old ``gym.spaces.Box`` the original uses: bounds, sampling by the caller, membership."""

        def __init__(self, low: np.ndarray, high: np.ndarray, dtype: object = None) -> None:
            self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)

        def contains(self, x: np.ndarray) -> bool:
            return bool(np.all(self.low <= x) and np.all(x <= self.high))

    gym = types.ModuleType("gym")
    gym.Env = object  # type: ignore[attr-defined]
    spaces = types.ModuleType("gym.spaces")
    spaces.Box = Box  # type: ignore[attr-defined]
    gym.spaces = spaces  # type: ignore[attr-defined]
    sys.modules["gym"], sys.modules["gym.spaces"] = gym, spaces
    sys.modules["pygame"] = types.ModuleType("pygame")


def find_original(path: Path) -> Path:
    """The authors' checkout root at ``path``, or a ``FileNotFoundError`` saying how to get it."""
    if not (path / ORIGINAL_ENV).is_file():
        raise FileNotFoundError(
            f"{path} does not contain the original Playground ({ORIGINAL_ENV}); get the authors' code with "
            f"`git clone https://github.com/flowersteam/Imagine` and pass that folder as --original")
    return path.resolve()


def load_original(root: Path) -> type:
    """The original's ``PlayGroundNavigationV1`` class, imported from ``root`` with its old dependencies stubbed."""
    saved = {name: sys.modules.get(name) for name in ("gym", "gym.spaces", "pygame")}
    stub_old_dependencies()
    sys.path.insert(0, str(root))
    try:
        module = importlib.import_module("src.playground_env.playgroundnavv1")
    finally:
        sys.path.remove(str(root))
        for name, previous in saved.items():  # the original keeps its references; others see the real modules
            if previous is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = previous
    return module.PlayGroundNavigationV1


def sample_scenes(rng: np.random.Generator, episodes: int, num_objects: int = NUM_OBJECTS) -> Scenes:
    """Random scenes: each object's kind from KIND_PROBS, its type uniform within the kind, random color, position
    and size."""
    kind_list = list(KIND_PROBS)
    kinds = rng.choice(np.array(kind_list, dtype=np.int64), p=list(KIND_PROBS.values()), size=(episodes, num_objects))
    by_kind = {k: [t for t in DEFAULT_VOCABULARY.types if kind_of(t) == k] for k in kind_list}
    type_names = [[str(rng.choice(by_kind[Kind(k)])) for k in row] for row in kinds]
    colors = [[str(rng.choice(COLORS)) for _ in row] for row in kinds]
    pos = rng.uniform(-POSITION_RANGE, POSITION_RANGE, size=(episodes, num_objects, 2))
    size = rng.uniform(*SIZE_RANGE, size=(episodes, num_objects))
    return Scenes(type_names, kinds, colors, pos, size)


def sample_actions(rng: np.random.Generator, episodes: int, steps: int) -> np.ndarray:
    """(E, T, 3) actions in [-1, 1]: a move on MOVE_PROB of the steps, the gripper closed on 3 steps in 4."""
    actions = rng.uniform(-1.0, 1.0, size=(episodes, steps, 3))
    actions[..., :2] *= (rng.uniform(size=(episodes, steps)) < MOVE_PROB)[..., None]
    actions[..., 2] = np.minimum(actions[..., 2] + GRIP_BIAS, 1.0)
    return actions


def empty_trajectory(episodes: int, steps: int, num_objects: int) -> Trajectory:
    """Zeroed arrays for a trajectory."""
    e, t, k = episodes, steps + 1, num_objects
    return Trajectory(np.zeros((e, t, 2)), np.zeros((e, t, k, 2)), np.zeros((e, t, k)), np.zeros((e, t), np.int64))


def run_original(env_class: type, scenes: Scenes, actions: np.ndarray) -> Trajectory:
    """The original Playground on each scene in turn (its own sampling overwritten by the scene), step by step."""
    episodes, steps, _ = actions.shape
    k = scenes.kinds.shape[1]
    out = empty_trajectory(episodes, steps, k)
    env = env_class(display=False, render_mode=False)
    for e in range(episodes):
        categories = [DEFAULT_VOCABULARY.category_of[t] for t in scenes.types[e]]
        env.reset_scene([dict(types=t, categories=c, colors=color)
                         for t, c, color in zip(scenes.types[e], categories, scenes.colors[e], strict=True)])
        env.agent_pos, env.gripper_state, env.object_grasped = np.zeros(2), -1, False
        for obj, p, s in zip(env.objects, scenes.pos[e], scenes.size[e], strict=True):
            obj.position, obj.size, obj.grasped = p.copy(), float(s), False
        for t in range(steps + 1):
            if t:
                env.step(actions[e, t - 1])
            out.agent[e, t] = env.agent_pos
            out.obj_pos[e, t] = [obj.position for obj in env.objects]
            out.size[e, t] = [obj.size for obj in env.objects]
            out.held[e, t] = next((i for i, obj in enumerate(env.objects) if obj.grasped), -1)
    return out


def run_backend(scenes: Scenes, actions: np.ndarray) -> Trajectory:
    """Our KinematicBackend with every episode as one arena, all stepped together."""
    from imagine_phys.envs.kinematic import KinematicBackend

    episodes, steps, _ = actions.shape
    k = scenes.kinds.shape[1]
    out = empty_trajectory(episodes, steps, k)
    backend = KinematicBackend(episodes, k)
    backend.reset_arenas(np.arange(episodes), scenes.pos, scenes.size, scenes.kinds)
    for t in range(steps + 1):
        if t:
            backend.step(np.ascontiguousarray(actions[:, t - 1]))
        out.agent[:, t], out.obj_pos[:, t] = backend.agent_pos, backend.obj_pos
        out.size[:, t], out.held[:, t] = backend.obj_size, backend.held
    return out


def divergences(a: Trajectory, b: Trajectory) -> np.ndarray:
    """(E, T+1, 4) bool: where agent position, object positions, sizes, held slot differ (exact comparison)."""
    return np.stack([(a.agent != b.agent).any(axis=-1), (a.obj_pos != b.obj_pos).any(axis=(-1, -2)),
                     (a.size != b.size).any(axis=-1), a.held != b.held], axis=-1)


QUANTITIES = ("agent position", "object positions", "sizes", "held slot")


def first_divergences(a: Trajectory, b: Trajectory) -> list[dict]:
    """For each diverging episode: its index, the first step where the states differ, what differs there, and the
    largest difference of a coordinate or size then (an ulp and a growth step of 0.04 are different bugs)."""
    diff = divergences(a, b)
    any_diff = diff.any(axis=-1)
    found = []
    for e in np.flatnonzero(any_diff.any(axis=1)):
        t = int(np.argmax(any_diff[e]))
        largest = max(np.abs(a.agent[e, t] - b.agent[e, t]).max(), np.abs(a.obj_pos[e, t] - b.obj_pos[e, t]).max(),
                      np.abs(a.size[e, t] - b.size[e, t]).max())
        found.append(dict(episode=int(e), step=t, differs=[q for q, d in zip(QUANTITIES, diff[e, t], strict=True) if d],
                          largest_difference=float(largest)))
    return found


def growth_counts(trajectory: Trajectory, kinds: np.ndarray) -> tuple[int, int]:
    """Growth events (an object larger than on the step before) and, of those, the carried-supply growths: the
    agent holds, after that step, a supply the grown object grows with."""
    grew = trajectory.size[:, 1:] > trajectory.size[:, :-1]  # (E, T, K)
    held = trajectory.held[:, 1:]  # (E, T)
    held_kind = np.take_along_axis(kinds, np.maximum(held, 0), axis=1)  # (E, T)
    carried = (held >= 0) & IS_SUPPLY[held_kind]
    feeds = GROWS_WITH[kinds[:, None, :], held_kind[:, :, None]] & carried[..., None]  # (E, T, K)
    return int(grew.sum()), int((grew & feeds).sum())


def check_seed(env_class: type, seed: int, episodes: int, steps: int) -> dict:
    """Run both on one seed's scenes and actions; the row of the table."""
    rng = np.random.default_rng(seed)
    scenes = sample_scenes(rng, episodes)
    actions = sample_actions(rng, episodes, steps)
    np.random.seed(seed)  # noqa: NPY002  (the original samples its own scene, overwritten, from the global one)
    original = run_original(env_class, scenes, actions)
    ours = run_backend(scenes, actions)
    diverging = first_divergences(original, ours)
    growths, carried = growth_counts(original, scenes.kinds)
    return dict(seed=seed, episodes=episodes, steps=steps, diverging_episodes=len(diverging),
                first_divergence=diverging[0] if diverging else None, growth_events=growths,
                carried_supply_growths=carried, grasps=int(((original.held[:, 1:] >= 0) &
                                                             (original.held[:, :-1] < 0)).sum()),
                divergences=diverging)


def file_digests(root: Path, relative: tuple[Path, ...]) -> dict[str, str]:
    """SHA-256 of files, so a result names the code it was computed from."""
    return {str(p): hashlib.sha256((root / p).read_bytes()).hexdigest() for p in relative}


def format_table(rows: list[dict]) -> str:
    """The per-seed table as fixed-width text."""
    header = ("seed", "episodes", "diverging", "first divergence (episode, step)", "growth events",
              "carried-supply growths")
    lines = [" | ".join(header)]
    for r in rows:
        first = r["first_divergence"]
        where = "-" if first is None else f"({first['episode']}, {first['step']}): {', '.join(first['differs'])}"
        lines.append(" | ".join(str(v) for v in (r["seed"], r["episodes"], r["diverging_episodes"], where,
                                                  r["growth_events"], r["carried_supply_growths"])))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--original", type=Path, required=True,
                        help="root of the authors' checkout (git clone https://github.com/flowersteam/Imagine)")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per seed")
    parser.add_argument("--steps", type=int, default=50, help="steps per episode")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", type=Path, default=Path("docs/results/kinematic_vs_original.json"))
    args = parser.parse_args(argv)
    try:
        root = find_original(args.original)
    except FileNotFoundError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    env_class = load_original(root)
    import imagine_phys.envs.kinematic as kinematic

    print(f"original: {root}\nbackend: {kinematic.__file__}")
    rows = [check_seed(env_class, seed, args.episodes, args.steps) for seed in args.seeds]
    print(format_table(rows))
    total = sum(r["diverging_episodes"] for r in rows)
    command = (f"python scripts/compare_with_original.py --original PATH --episodes {args.episodes} "
               f"--steps {args.steps} --seeds {' '.join(map(str, args.seeds))} --out {shlex.quote(str(args.out))}")
    result = dict(command=command,
                  original_files=file_digests(root, ORIGINAL_FILES), compared=list(QUANTITIES),
                  diverging_episodes=total, seeds=rows)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"{total} of {sum(r['episodes'] for r in rows)} episodes diverge; wrote {args.out}")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
