"""Episode recordings read back with ``rerun.chunk.RrdReader``: entities, row counts, positions, text, timelines."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import rerun as rr

import imagine_phys  # noqa: F401  (registers the envs)
from imagine_phys.expert import ScriptedExpert
from imagine_phys.viz.episode import EpisodeMeta
from imagine_phys.viz.readback import read_columns, verify
from imagine_phys.viz.recorder import EpisodeRecorder
from imagine_phys.viz.wrappers import RecordEpisodes

KINEMATIC = "ImaginePhys/PlaygroundKinematic-v0"
PHYSICS = "ImaginePhys/PlaygroundPhysics-v0"
T = 50


def run_recorded(env_id: str, path: Path, goals: list[str], *, every: int = 1, seed: int = 0, **kwargs):
    """Run expert episodes through RecordEpisodes; return the env states seen at every row (with the reward of the
    step that led there) and the infos."""
    env = RecordEpisodes(gym.make(env_id), path, every=every, **kwargs)
    backend = env.unwrapped.playground.backend
    expert = ScriptedExpert()
    states, infos = [], []

    def snapshot() -> dict:
        return {"agent": backend.agent_pos[0].copy(), "obj": backend.obj_pos[0].copy(),
                "size": backend.obj_size[0].copy(), "held": int(backend.held[0]),
                "closed": bool(backend.gripper_closed[0])}

    for e, goal in enumerate(goals):
        env.reset(seed=seed + e, options={"goal": goal})
        episode = [snapshot()]
        done = False
        while not done:
            _, reward, terminated, truncated, info = env.step(expert.act(env.unwrapped.playground)[0])
            episode.append({**snapshot(), "reward": float(reward)})  # the reward of the step that led here
            done = terminated or truncated
        states.append(episode)
        infos.append(info)
    env.close()
    return states, infos


@pytest.fixture(scope="module")
def kinematic_recording(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("rec") / "kinematic.rrd"
    states, infos = run_recorded(KINEMATIC, path, ["Grasp any animal", "Go top left"])
    return path, states, infos, read_columns(path)


def test_file_verifies(kinematic_recording) -> None:
    path, *_ = kinematic_recording
    result = verify(path)
    assert result.returncode == 0, result.stderr


def changes(values: list, episode_length: int) -> int:
    """Rows a recording sends for per-state ``values``: each episode's first state, then each change."""
    rows = 0
    for t, value in enumerate(values):
        if t % episode_length == 0 or not np.array_equal(value, values[t - 1]):
            rows += 1
    return rows


def test_entities_and_row_counts(kinematic_recording) -> None:
    _, states, _, cols = kinematic_recording
    flat = [s for episode in states for s in episode]
    rows = len(flat)
    assert rows == 2 * (T + 1)
    held = [s["obj"][s["held"]] if s["held"] >= 0 else None for s in flat]
    expected = {  # rows sent: changes only (an entity at rest costs nothing), and every episode's first state
        ("world/agent", "Points2D:positions"): changes([np.r_[s["agent"], s["closed"]] for s in flat], T + 1),
        ("world/objects", "Points2D:positions"): changes([np.c_[s["obj"], s["size"]] for s in flat], T + 1),
        ("world/labels", "Points2D:positions"): changes([np.c_[s["obj"], s["size"]] for s in flat], T + 1),
        ("world/grasp", "LineStrips2D:strips"): changes(
            [None if h is None else np.r_[s["agent"], h] for s, h in zip(flat, held, strict=True)], T + 1),
    }
    for (entity, comp), count in expected.items():
        assert len(cols[entity][comp]) == count, entity
        assert 2 <= count < rows, entity  # the expert rests and objects stay put: fewer rows than states
        assert {0, T + 1} <= set(cols[entity][comp].times["step"]), entity
    assert len(cols["world/contacts"]["LineStrips2D:strips"]) >= 2
    for entity, comp in [("world/objects", "Points2D:labels"), ("world/goal", "Points2D:labels"),
                         ("episode/goal", "TextDocument:text")]:
        assert len(cols[entity][comp]) == 2, entity
    assert len(cols["episode/descriptions"]["TextDocument:text"]) == 4  # placeholder + descriptions per episode
    oracle = cols["reward/oracle"]["Scalars:scalars"]
    assert 4 <= len(oracle) < 2 * T  # a flat reward is drawn by the ends of its runs; none for the reset rows
    steps = [t for t, s in enumerate(flat) if "reward" in s]
    assert [v[0] for v in oracle.latest_at("step", steps)] == [flat[t]["reward"] for t in steps]
    assert 1.0 in [flat[t]["reward"] for t in steps]  # the expert's success is in the plot
    assert cols["world/walls"]["LineStrips2D:strips"].static
    assert "world/physics/circles" not in cols  # kinematic: no Space to draw


def test_positions_match_env_states(kinematic_recording) -> None:
    _, states, _, cols = kinematic_recording
    flat = [s for episode in states for s in episode]
    steps = range(len(flat))

    def at(entity: str, comp: str) -> list:
        return cols[entity][comp].latest_at("step", steps)

    agent = np.array(at("world/agent", "Points2D:positions"), dtype=np.float64)[:, 0]
    objects = np.array(at("world/objects", "Points2D:positions"), dtype=np.float64)
    radii = np.array(at("world/objects", "Points2D:radii"), dtype=np.float64)
    np.testing.assert_allclose(agent, [s["agent"] for s in flat], atol=1e-6)
    np.testing.assert_allclose(objects, [s["obj"] for s in flat], atol=1e-6)
    np.testing.assert_allclose(radii, [s["size"] / 2 for s in flat], atol=1e-6)
    labels = np.array(at("world/labels", "Points2D:positions"), dtype=np.float64)
    np.testing.assert_allclose(labels[..., 0], objects[..., 0], atol=1e-6)
    assert (labels[..., 1] < objects[..., 1] - radii).all()  # under each object
    closed = np.array([s["closed"] for s in flat])
    assert closed.any() and (~closed).any()
    colors = [c[0] for c in at("world/agent", "Points2D:colors")]  # the agent's color tells the gripper state
    when_closed = {colors[t] for t in np.flatnonzero(closed)}
    when_open = {colors[t] for t in np.flatnonzero(~closed)}
    assert len(when_closed) == 1 and len(when_open) == 1 and when_closed != when_open


def test_grasp_strip_exactly_while_held(kinematic_recording) -> None:
    _, states, _, cols = kinematic_recording
    flat = [s for episode in states for s in episode]
    strips = cols["world/grasp"]["LineStrips2D:strips"].latest_at("step", range(len(flat)))
    held = [s["held"] for s in flat]
    assert any(h >= 0 for h in held), "the expert should grasp the animal"
    for s, h, strip in zip(flat, held, strips, strict=True):
        assert len(strip) == (1 if h >= 0 else 0)
        if h >= 0:
            np.testing.assert_allclose(strip[0], [s["agent"], s["obj"][h]], atol=1e-6)


def test_timelines(kinematic_recording) -> None:
    _, _, _, cols = kinematic_recording
    seen = set()
    for entity, components in cols.items():
        for comp, col in components.items():
            if col.static:
                continue
            steps = np.array(col.times["step"])
            np.testing.assert_allclose(col.times["sim_time"], steps * 0.1, atol=1e-6, err_msg=f"{entity} {comp}")
            assert (np.array(col.times["episode"]) == steps // (T + 1)).all(), (entity, comp)
            seen.update(steps.tolist())
    # episodes follow each other on the step timeline, each from its first state (always sent) to its last (the
    # reward plot's last sample); the states in between are sent where something changed
    assert {0, T, T + 1, 2 * T + 1} <= seen <= set(range(2 * (T + 1)))


def test_goal_labels_and_descriptions(kinematic_recording) -> None:
    _, _, infos, cols = kinematic_recording
    goals = cols["world/goal"]["Points2D:labels"].sorted_by("step")
    assert [g[0] for g in goals] == ["Grasp any animal", "Go top left"]
    assert "Grasp any animal" in cols["episode/goal"]["TextDocument:text"].sorted_by("step")[0][0]
    labels = cols["world/objects"]["Points2D:labels"].sorted_by("step")[0]
    assert len(labels) == 3 and all(label.split()[0] in ("red", "blue", "green") for label in labels)
    texts = [t[0] for t in cols["episode/descriptions"]["TextDocument:text"].sorted_by("step")]
    assert "in progress" in texts[0] and "in progress" in texts[2]
    for text, info in zip((texts[1], texts[3]), infos, strict=True):
        said = info["descriptions"]["train"] + info["descriptions"]["test"]
        assert said and all(goal in text for goal in said)
    assert "Grasp any animal" in texts[1]  # the expert succeeded and the social partner said so


def test_every_k_episodes(tmp_path: Path) -> None:
    path = tmp_path / "every.rrd"
    run_recorded(KINEMATIC, path, ["Go left"] * 5, every=2)
    cols = read_columns(path)
    assert sorted(cols["episode/goal"]["TextDocument:text"].times["episode"]) == [0, 1, 2]
    assert max(cols["reward/oracle"]["Scalars:scalars"].times["step"]) == 3 * (T + 1) - 1
    assert sorted(set(cols["world/agent"]["Points2D:positions"].times["episode"])) == [0, 1, 2]


def test_small_flushes_give_the_same_rows(tmp_path: Path) -> None:
    one, many = tmp_path / "one.rrd", tmp_path / "many.rrd"
    run_recorded(KINEMATIC, one, ["Go left", "Grasp any plant", "Go right"])
    run_recorded(KINEMATIC, many, ["Go left", "Grasp any plant", "Go right"], flush_steps=10)
    a, b = read_columns(one), read_columns(many)
    for entity in ("world/agent", "world/objects", "world/grasp", "reward/oracle"):
        for comp, col in a[entity].items():
            if not col.static:
                assert col.sorted_by("step") == b[entity][comp].sorted_by("step"), (entity, comp)


def test_learned_reward_rows(tmp_path: Path) -> None:
    path = tmp_path / "learned.rrd"

    def scorer(states: np.ndarray, goal: str) -> tuple[np.ndarray, np.ndarray]:
        r = np.clip(states[:, [37, 76, 115]] * 3.0, 0.0, 1.0)  # object sizes: any function of the states, (R, 3)
        return r, r.max(axis=1)

    run_recorded(KINEMATIC, path, ["Grow any animal"], scorer=scorer)
    cols = read_columns(path)
    states, _ = run_recorded(KINEMATIC, path.with_name("again.rrd"), ["Grow any animal"])
    expected = np.clip(np.array([s["size"] for s in states[0]]) * 3.0, 0.0, 1.0)  # the scorer, from env states
    objects = cols["reward/learned/objects"]["Scalars:scalars"]
    output = cols["reward/learned/or"]["Scalars:scalars"]
    assert all(len(v) == 3 for v in objects.values) and len(objects) <= T + 1
    np.testing.assert_allclose(objects.latest_at("step", range(T + 1)), expected, atol=1e-6)
    np.testing.assert_allclose([v[0] for v in output.latest_at("step", range(T + 1))], expected.max(axis=1), atol=1e-6)


def test_contact_events_on_onsets(tmp_path: Path) -> None:
    """Events fire when a supply contact starts, not while it lasts; the text says whether it feeds."""
    path = tmp_path / "events.rrd"
    rec = rr.RecordingStream("test", recording_id="events")
    rec.save(path)
    recorder = EpisodeRecorder(rec, contact_margin=None)
    meta = EpisodeMeta("Grow any plant", ("water", "cactus", "lamp"), ("blue", "green", "red"),
                       np.array([[0.2, 0.2, 0.85], [0.05, 0.5, 0.05], [0.6, 0.05, 0.05]]))
    recorder.begin(meta)
    touching = {2, 3, 4, 7}
    for t in range(10):
        contacts = np.zeros((3, 3), dtype=bool)
        if t in touching:
            contacts[0, 1] = contacts[1, 0] = True
        if t == 5:
            contacts[0, 2] = contacts[2, 0] = True
        recorder.add_step(np.zeros(2), False, np.zeros((3, 2)), np.full(3, 0.25), -1, contacts=contacts)
    recorder.end({"train": ["Go center"], "test": [], "extra": []})
    recorder.close()
    rec.flush()
    rec.disconnect()
    events = read_columns(path)["episode/contacts"]["TextLog:text"]
    assert sorted(events.times["step"]) == [2, 5, 7]
    texts = [t[0] for t in events.sorted_by("step")]
    assert texts[0] == "blue water touches green cactus (feeds it)"
    assert texts[1] == "blue water touches red lamp (attempted grow)"
    strips = read_columns(path)["world/contacts"]["LineStrips2D:strips"]
    # the first row, then each change (t = 5 draws another pair, but at the same place here: nothing new to see)
    assert sorted(strips.times["step"]) == [0, 2, 6, 7, 8]
    assert [len(s) for s in strips.latest_at("step", range(10))] == [
        1 if t in touching or t == 5 else 0 for t in range(10)]


def test_physics_recording_holds_the_joint_while_held(tmp_path: Path) -> None:
    path = tmp_path / "physics.rrd"
    states, _ = run_recorded(PHYSICS, path, ["Grasp any animal", "Grow any plant"])
    flat = [s for episode in states for s in episode]
    held = np.array([s["held"] for s in flat])
    assert (held >= 0).any() and (held < 0).any()
    cols = read_columns(path)
    assert verify(path).returncode == 0
    steps = range(len(flat))
    joints = cols["world/physics/joints"]["LineStrips2D:strips"].latest_at("step", steps)
    assert [len(j) for j in joints] == [1 if h >= 0 else 0 for h in held]
    for s, h, joint in zip(flat, held, joints, strict=True):
        if h >= 0:  # strip: agent centre → pivot → pivot → object centre
            np.testing.assert_allclose(joint[0][0], s["agent"], atol=1e-5)
            np.testing.assert_allclose(joint[0][3], s["obj"][h], atol=1e-5)
    drives = cols["world/physics/drives"]["LineStrips2D:strips"].latest_at("step", steps)
    assert all(len(d) == 1 for d in drives)  # the agent's drive to its control body, always there
    circles = np.array(cols["world/physics/circles"]["Ellipses2D:centers"].latest_at("step", steps))
    np.testing.assert_allclose(circles[:, 1:], [s["obj"] for s in flat], atol=1e-5)  # [agent, objects]
    np.testing.assert_allclose(circles[:, 0], [s["agent"] for s in flat], atol=1e-5)
    half = np.array(cols["world/physics/circles"]["Ellipses2D:half_sizes"].latest_at("step", steps))
    np.testing.assert_allclose(half[:, 1:, 0], [s["size"] / 2 for s in flat], atol=1e-5)
    colors = cols["world/physics/circles"]["Ellipses2D:colors"]
    assert len(colors) == 2 and all(len(c) == 4 for c in colors.values)  # once per episode: they do not change
    assert len(cols["world/physics/static"]["LineStrips2D:strips"].values[0]) == 4  # the four walls


def test_vector_envs_are_refused(tmp_path: Path) -> None:
    vec = gym.make_vec(KINEMATIC, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(TypeError):  # gymnasium refuses a VectorEnv in a Wrapper; our guard covers N-arena envs
        RecordEpisodes(vec, tmp_path / "v.rrd")
    vec.close()


def test_sends_after_flush_seconds_even_with_a_small_buffer(tmp_path: Path) -> None:
    """A long recording reaches the file at least every ``flush_seconds`` (a killed process loses little)."""
    meta = EpisodeMeta("Go left", ("cat", "dog", "lamp"), ("red", "blue", "green"), np.full((3, 3), 0.5))
    for seconds, kept in ((0.0, 0), (None, 1)):
        rec = rr.RecordingStream("test", recording_id=f"flush-{seconds}")
        rec.save(tmp_path / f"flush_{seconds}.rrd")
        recorder = EpisodeRecorder(rec, flush_seconds=seconds)
        recorder.begin(meta)
        recorder.add_step(np.zeros(2), False, np.zeros((3, 2)), np.full(3, 0.25), -1)
        recorder.end()
        assert len(recorder._blocks) == kept  # sent at once, or still buffered (flush_steps is far)
        recorder.close()
        rec.disconnect()
        assert len(read_columns(tmp_path / f"flush_{seconds}.rrd")["world/agent"]["Points2D:positions"]) == 1
