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
    """Run expert episodes through RecordEpisodes; return the env states seen at every row and the infos."""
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
            _, _, terminated, truncated, info = env.step(expert.act(env.unwrapped.playground)[0])
            episode.append(snapshot())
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


def test_entities_and_row_counts(kinematic_recording) -> None:
    _, states, _, cols = kinematic_recording
    rows = sum(len(e) for e in states)
    assert rows == 2 * (T + 1)
    for entity, comp in [("world/agent", "Points2D:positions"), ("world/gripper/open", "Ellipses2D:centers"),
                         ("world/gripper/closed", "Ellipses2D:centers"),
                         ("world/objects", "Points2D:positions"), ("world/grasp", "LineStrips2D:strips"),
                         ("world/contacts", "LineStrips2D:strips"), ("world/labels", "Points2D:positions")]:
        assert len(cols[entity][comp]) == rows, entity
    for entity, comp in [("world/objects", "Points2D:labels"), ("world/goal", "Points2D:labels"),
                         ("episode/goal", "TextDocument:text")]:
        assert len(cols[entity][comp]) == 2, entity
    assert len(cols["episode/descriptions"]["TextDocument:text"]) == 4  # placeholder + descriptions per episode
    assert len(cols["reward/oracle"]["Scalars:scalars"]) == 2 * T  # no reward for the reset rows
    assert cols["world/walls"]["LineStrips2D:strips"].static
    assert "world/physics/circles" not in cols  # kinematic: no Space to draw


def test_positions_match_env_states(kinematic_recording) -> None:
    _, states, _, cols = kinematic_recording
    flat = [s for episode in states for s in episode]
    agent = np.array(cols["world/agent"]["Points2D:positions"].sorted_by("step"), dtype=np.float64)[:, 0]
    objects = np.array(cols["world/objects"]["Points2D:positions"].sorted_by("step"), dtype=np.float64)
    radii = np.array(cols["world/objects"]["Points2D:radii"].sorted_by("step"), dtype=np.float64)
    np.testing.assert_allclose(agent, [s["agent"] for s in flat], atol=1e-6)
    np.testing.assert_allclose(objects, [s["obj"] for s in flat], atol=1e-6)
    np.testing.assert_allclose(radii, [s["size"] / 2 for s in flat], atol=1e-6)
    closed = np.array([s["closed"] for s in flat])
    assert closed.any() and (~closed).any()
    rings = {state: cols[f"world/gripper/{state}"]["Ellipses2D:centers"].sorted_by("step")
             for state in ("open", "closed")}
    assert [len(r) for r in rings["closed"]] == closed.astype(int).tolist()  # one ring, in the state's style
    assert [len(r) for r in rings["open"]] == (~closed).astype(int).tolist()
    sizes = {state: cols[f"world/gripper/{state}"]["Ellipses2D:half_sizes"].sorted_by("step") for state in rings}
    assert [len(h) for h in sizes["closed"]] == closed.astype(int).tolist()  # no ring drawn in the other state
    radius = {state: next(h for h in sizes[state] if h)[0][0] for state in rings}
    assert radius["closed"] < radius["open"]


def test_grasp_strip_exactly_while_held(kinematic_recording) -> None:
    _, states, _, cols = kinematic_recording
    flat = [s for episode in states for s in episode]
    strips = cols["world/grasp"]["LineStrips2D:strips"].sorted_by("step")
    held = [s["held"] for s in flat]
    assert any(h >= 0 for h in held), "the expert should grasp the animal"
    for s, h, strip in zip(flat, held, strips, strict=True):
        assert len(strip) == (1 if h >= 0 else 0)
        if h >= 0:
            np.testing.assert_allclose(strip[0], [s["agent"], s["obj"][h]], atol=1e-6)


def test_timelines(kinematic_recording) -> None:
    _, _, _, cols = kinematic_recording
    times = cols["world/agent"]["Points2D:positions"].times
    steps = sorted(times["step"])
    assert steps == list(range(2 * (T + 1)))
    order = np.argsort(times["step"])
    sim = np.array(times["sim_time"])[order]
    np.testing.assert_allclose(sim, np.arange(2 * (T + 1)) * 0.1, atol=1e-6)
    episodes = np.array(times["episode"])[order]
    assert (episodes == np.repeat([0, 1], T + 1)).all()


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
    assert len(cols["world/agent"]["Points2D:positions"]) == 3 * (T + 1)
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
    objects = cols["reward/learned/objects"]["Scalars:scalars"]
    output = cols["reward/learned/or"]["Scalars:scalars"]
    assert len(objects) == T + 1 and all(len(v) == 3 for v in objects.values)
    np.testing.assert_allclose([max(v) for v in objects.sorted_by("step")],
                               [v[0] for v in output.sorted_by("step")])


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
    strips = read_columns(path)["world/contacts"]["LineStrips2D:strips"].sorted_by("step")
    assert [len(s) for s in strips] == [1 if t in touching or t == 5 else 0 for t in range(10)]


def test_physics_recording_holds_the_joint_while_held(tmp_path: Path) -> None:
    path = tmp_path / "physics.rrd"
    states, _ = run_recorded(PHYSICS, path, ["Grasp any animal", "Grow any plant"])
    flat = [s for episode in states for s in episode]
    held = np.array([s["held"] for s in flat])
    assert (held >= 0).any() and (held < 0).any()
    cols = read_columns(path)
    assert verify(path).returncode == 0
    joints = cols["world/physics/joints"]["LineStrips2D:strips"].sorted_by("step")
    assert [len(j) for j in joints] == [1 if h >= 0 else 0 for h in held]
    for s, h, joint in zip(flat, held, joints, strict=True):
        if h >= 0:  # strip: agent centre → pivot → pivot → object centre
            np.testing.assert_allclose(joint[0][0], s["agent"], atol=1e-5)
            np.testing.assert_allclose(joint[0][3], s["obj"][h], atol=1e-5)
    drives = cols["world/physics/drives"]["LineStrips2D:strips"].sorted_by("step")
    assert all(len(d) == 1 for d in drives)  # the agent's drive to its control body, always there
    circles = cols["world/physics/circles"]["Ellipses2D:centers"].sorted_by("step")
    np.testing.assert_allclose(np.array(circles)[:, 1:], [s["obj"] for s in flat], atol=1e-5)  # [agent, objects]
    assert len(cols["world/physics/static"]["LineStrips2D:strips"].values[0]) == 4  # the four walls


def test_vector_envs_are_refused(tmp_path: Path) -> None:
    vec = gym.make_vec(KINEMATIC, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(TypeError):  # gymnasium refuses a VectorEnv in a Wrapper; our guard covers N-arena envs
        RecordEpisodes(vec, tmp_path / "v.rrd")
    vec.close()
