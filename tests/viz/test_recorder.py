"""Recorder: real worlds and envs recorded to real .rrd files, read back with rerun's RrdReader."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from viz_helpers import read_rrd, registered_strategies, xy

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.errors import ConfigError
from pedsimkit.viz import NullRecorder, Recorder, RecorderConfig, open_recorder

STEPS = 30


def _run_world(path: Path, behavior: str | dict[str, float], steps: int = STEPS, **cfg: object) -> World:
    scene = make_scene("random", np.random.default_rng(3), behavior)
    world = World([scene], WorldConfig(dt=0.1), seed=3)
    policy = get_registry().policy("straight")
    with Recorder(path, RecorderConfig(**cfg), recording_id="test") as rec:  # type: ignore[arg-type]
        rec.log_world(world)
        for _ in range(steps):
            events = world.step(policy.act({}, world.state))
            rec.log_world(world, events)
    return world


@pytest.fixture(scope="module")
def world_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, World]:
    names = registered_strategies("orca", "sfm")
    path = tmp_path_factory.mktemp("rec") / "world.rrd"
    behavior = names[0] if len(names) == 1 else dict.fromkeys(names, 0.5)
    world = _run_world(path, behavior)
    return read_rrd(path), world


PER_FRAME = [
    "/env0/world/pedestrians",
    "/env0/world/pedestrians/legs",
    "/env0/world/robots",
    "/env0/world/robots/heading",
    "/env0/world/goals",
]


def test_world_entities_have_one_row_per_frame(world_recording):
    entities, world = world_recording
    for path in PER_FRAME:
        assert path in entities, path
        assert entities[path].steps == list(range(STEPS + 1)), path
    # Trails are sampled every trail_stride frames (and when an agent enters or leaves the scene).
    stride = RecorderConfig().trail_stride
    assert entities["/env0/world/trails/pedestrians"].steps == list(range(0, STEPS + 1, stride))
    assert set(range(0, STEPS + 1, stride)) <= set(entities["/env0/world/trails/robots"].steps)
    # sim_time: exact multiples of dt, in nanoseconds.
    assert entities["/env0/world/pedestrians"].column("sim_time") == [t * 100_000_000 for t in range(STEPS + 1)]
    # Static scene geometry is logged once, at the first frame.
    for path in ["/env0/world/bounds", "/env0/world/obstacles/polygons", "/env0/world/obstacles/circles"]:
        assert entities[path].steps == [0], path
    # One robot panel per robot, frames counted on the same timeline.
    for r in range(world.state.robots.count):
        assert entities[f"/env0/robot{r}/action"].steps == list(range(STEPS + 1))


def test_world_agents_match_the_final_state(world_recording):
    entities, world = world_recording
    p, r = world.state.pedestrians, world.state.robots
    last = entities["/env0/world/pedestrians"].rows[-1]
    np.testing.assert_allclose(xy(last["Cylinders3D:centers"]), p.position[0, p.valid[0]], atol=1e-5)
    np.testing.assert_allclose(last["Cylinders3D:radii"], p.radius[0, p.valid[0]], atol=1e-6)
    legs = entities["/env0/world/pedestrians/legs"].rows[-1]
    assert len(legs["Cylinders3D:centers"]) == 2 * int(p.valid[0].sum())
    robots = entities["/env0/world/robots"].rows[-1]
    np.testing.assert_allclose(xy(robots["Cylinders3D:centers"]), r.position[0, r.present[0]], atol=1e-5)
    # Each pedestrian's trail ends where the pedestrian is (STEPS is a sample frame), starts where it began.
    trails = entities["/env0/world/trails/pedestrians"].rows[-1]["LineStrips3D:strips"]
    ends = np.array([strip[-1][:2] for strip in trails])
    np.testing.assert_allclose(ends, p.position[0, p.valid[0]], atol=1e-5)
    first = entities["/env0/world/pedestrians"].rows[0]
    starts = np.array([strip[0][:2] for strip in trails])
    np.testing.assert_allclose(starts, xy(first["Cylinders3D:centers"]), atol=1e-5)


def test_each_version_of_the_legend_is_a_static_chunk_of_its_own(tmp_path):
    """A later static chunk replaces an earlier one when rerun loads or optimises a file, but rows
    sharing a chunk all stay: so each legend must be a chunk of its own, or what a file holds would
    depend on the SDK's 200 ms batching (the same seed once gave recordings that differed)."""
    from rerun.chunk import RrdReader

    path = tmp_path / "legend.rrd"
    strategies = registered_strategies("orca", "sfm")
    _run_world(path, dict.fromkeys(strategies, 1 / len(strategies)), steps=3)
    batches = [
        chunk.to_record_batch()
        for chunk in RrdReader(str(path)).stream().to_chunks()
        if chunk.entity_path == "/" and chunk.is_static
    ]
    legends = [
        b.column("AnnotationContext:context").to_pylist()
        for b in batches
        if "AnnotationContext:context" in b.schema.names
    ]
    assert len(legends) >= 2 and all(len(rows) == 1 for rows in legends)  # robot only; then the strategies
    first, last = legends[0][0][0], legends[-1][0][0]  # (row, instance): the classes
    assert [c["class_description"]["info"]["label"] for c in first] == ["robot"] and len(last) == 1 + len(strategies)


def test_world_strategy_legend_and_colours(world_recording):
    entities, world = world_recording
    context = entities["/"].static["AnnotationContext:context"][0]
    labels = {c["class_id"]: c["class_description"]["info"]["label"] for c in context}
    assert labels[0] == "robot"
    p = world.state.pedestrians
    row = entities["/env0/world/pedestrians"].rows[-1]
    names = [world.state.strategy_names[s] for s in p.strategy[0, p.valid[0]]]
    assert [labels[c] for c in row["Cylinders3D:class_ids"]] == names


@pytest.mark.parametrize(
    ("strategy", "keys"),
    [
        ("orca", ["orca/preferred_velocity", "orca/new_velocity"]),
        ("sfm", ["sfm/desired", "sfm/social", "sfm/obstacle", "sfm/look_ahead"]),
    ],
)
def test_debug_layer_draws_the_strategy_internals(tmp_path, strategy, keys):
    registered_strategies(strategy)
    world = _run_world(tmp_path / "d.rrd", strategy, steps=5)
    entities = read_rrd(tmp_path / "d.rrd")
    behavior = world.behaviors[strategy]
    info = behavior.debug_info()
    mine = world.state.strategy_mask(strategy)[0]
    for key in keys:
        path = f"/env0/world/debug/{key}"
        assert entities[path].steps == [1, 2, 3, 4, 5], path
        row = entities[path].rows[-1]
        scale = 1.0 if "velocity" in key else RecorderConfig().force_scale
        np.testing.assert_allclose(xy(row["Arrows3D:vectors"]), info[key][0, mine] * scale, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(xy(row["Arrows3D:origins"]), world.state.pedestrians.position[0, mine], atol=1e-5)


def test_collision_and_arrival_become_text_and_markers(tmp_path):
    registered_strategies("static")
    scene = Scene(
        pedestrians=[PedestrianSpec(position=(2.0, 0.0), goal=(2.0, 0.0), behavior="static")],
        robots=[RobotSpec(position=(0.0, 0.0), goal=(4.0, 0.0))],
        bounds=(-2.0, -2.0, 6.0, 2.0),
        name="blocked",
    )
    world = World([scene], WorldConfig(dt=0.1), seed=0)
    policy = get_registry().policy("straight")
    with Recorder(tmp_path / "c.rrd") as rec:
        rec.log_world(world)
        for _ in range(40):
            rec.log_world(world, world.step(policy.act({}, world.state)))
    entities = read_rrd(tmp_path / "c.rrd")
    texts = [t for row in entities["/env0/events"].rows for t in row["TextLog:text"]]
    assert texts[0] == "scene 'blocked' started"
    assert "robot 0: collision with pedestrian 0 (static)" in texts
    levels = {
        t: lvl
        for row in entities["/env0/events"].rows
        for t, lvl in zip(row["TextLog:text"], row["TextLog:level"], strict=True)
    }
    assert levels["robot 0: collision with pedestrian 0 (static)"] == "WARN"
    markers = entities["/env0/world/events"].rows[-1]
    assert "collision" in markers["Points3D:labels"]
    hit = xy(markers["Points3D:positions"])[markers["Points3D:labels"].index("collision")]
    assert abs(hit[0] - 2.0) < 0.6 and abs(hit[1]) < 1e-6  # where the robot met the pedestrian


def test_flush_every_does_not_change_the_content(tmp_path):
    names = registered_strategies("sfm", "orca", "constant-velocity")
    _run_world(tmp_path / "a.rrd", names[0], steps=12, flush_every=1)
    _run_world(tmp_path / "b.rrd", names[0], steps=12, flush_every=5)
    a, b = read_rrd(tmp_path / "a.rrd"), read_rrd(tmp_path / "b.rrd")
    assert a.keys() == b.keys()
    for path in PER_FRAME:
        assert [{k: v for k, v in row.items()} for row in a[path].rows] == list(b[path].rows), path


def test_env_step_records_maps_rewards_and_policy(tmp_path):
    registry = get_registry()
    if not {"sensor-map", "ped-map", "goal"} <= set(registry.names("sensor")):
        pytest.skip("the stock map sensors are not registered")
    names = registered_strategies("orca", "sfm")
    from pedsimkit.envs import CrowdNavVecEnv, EnvConfig, EnvGroup

    env = CrowdNavVecEnv(EnvConfig(groups=[EnvGroup(scenario="random", behavior=names[0], count=2)], seed=1))
    rng = np.random.default_rng(0)
    obs = env.reset()
    steps = 8
    with Recorder(tmp_path / "env.rrd", RecorderConfig(envs=[1])) as rec:
        rec.log_env_step(env, obs)
        for _ in range(steps):
            actions = rng.integers(0, 28, env.num_agents)
            probs = rng.dirichlet(np.ones(28), env.num_agents)
            obs, reward, _, _, info = env.step(actions)
            rec.log_env_step(
                env,
                obs,
                reward,
                info,
                actions=actions,
                policy_info={"action_probs": probs, "value": reward * 2.0},
            )
    entities = read_rrd(tmp_path / "env.rrd")
    assert not any(p.startswith("/env0/") for p in entities)
    agents = np.nonzero(env.agent_env == 1)[0]
    for a in agents:
        base = f"/env1/robot{env.agent_robot[a]}"
        image = entities[f"{base}/sensor_map"]
        fmt = image.static["Image:format"][0]
        assert (fmt["width"], fmt["height"]) == (48, 48)
        assert image.steps == list(range(steps + 1))
        buffer = np.asarray(image.rows[-1]["Image:buffer"][0], dtype=np.uint8).reshape(48, 48)
        np.testing.assert_array_equal(buffer, np.rint(obs["sensor_map"][a, 0] * 255).astype(np.uint8))
        for channel in ("occupancy", "vx", "vy"):
            assert f"{base}/ped_map/{channel}" in entities
        vx = entities[f"{base}/ped_map/vx"]
        assert len(vx.rows[-1]["Image:buffer"][0]) == 48 * 48 * 3  # RGB diverging colours
        assert entities[f"{base}/reward"].steps == list(range(1, steps + 1))
        np.testing.assert_allclose(entities[f"{base}/reward"].rows[-1]["Scalars:scalars"], [reward[a]])
        bars = entities[f"{base}/policy/action_probs"].rows[-1]["BarChart:values"][0]
        assert bars["shape"] == [28]
        np.testing.assert_allclose(bars["buffer"], probs[a], rtol=1e-6)
        np.testing.assert_allclose(entities[f"{base}/policy/value"].rows[-1]["Scalars:scalars"], [2 * reward[a]])
    scans = [p for p in entities if p.startswith("/env1/world/scans/")]
    assert scans, "the sensor map's laser returns are drawn"


def test_training_scalars_and_iteration_timeline(tmp_path):
    names = registered_strategies("sfm", "orca", "constant-velocity")
    scene = make_scene("circular", np.random.default_rng(0), names[0])
    world = World([scene], seed=0)
    with Recorder(tmp_path / "t.rrd") as rec:
        for it in range(3):
            rec.log_scalars({"mean_reward": float(it), "success_rate": 0.5}, iteration=it)
        rec.set_iteration(2)
        rec.log_world(world)
        rec.log_world(world, world.step())
        rec.set_iteration(None)
    entities = read_rrd(tmp_path / "t.rrd")
    curve = entities["/train/mean_reward"]
    assert [row["iteration"] for row in curve.rows] == [0, 1, 2]
    assert [row["Scalars:scalars"] for row in curve.rows] == [[0.0], [1.0], [2.0]]
    assert [row["iteration"] for row in entities["/env0/world/pedestrians"].rows] == [2, 2]


def test_null_recorder_does_nothing(tmp_path, monkeypatch):
    class Untouchable:
        def __getattr__(self, name: str) -> None:
            raise AssertionError(f"a disabled recorder read {name!r}")

    rec = open_recorder(None)
    assert isinstance(rec, NullRecorder) and not rec.enabled
    monkeypatch.chdir(tmp_path)
    with rec:
        rec.log_world(Untouchable(), Untouchable())  # type: ignore[arg-type]
        rec.log_env_step(Untouchable(), Untouchable(), Untouchable(), Untouchable(), actions=Untouchable())
        rec.log_state(Untouchable())  # type: ignore[arg-type]
        rec.log_scalars(Untouchable(), iteration=1)  # type: ignore[arg-type]
        rec.log_text("x")
        rec.set_iteration(3)
        rec.begin_episode("e")
        rec.flush()
    assert list(tmp_path.iterdir()) == []


def test_bad_settings_are_one_line_errors(tmp_path):
    world = World([make_scene("empty", np.random.default_rng(0), registered_strategies("static")[0])])
    with (
        Recorder(tmp_path / "x.rrd", RecorderConfig(envs=[0, 3])) as rec,
        pytest.raises(ConfigError, match=re.escape("recorder: envs [3] are not in the batch of 1 environments")),
    ):
        rec.log_world(world)
    with pytest.raises(ConfigError, match=re.escape("the directory")):
        Recorder(tmp_path / "missing" / "x.rrd")
    with pytest.raises(ConfigError, match=re.escape("give either a file path or a rerun stream")):
        Recorder()
    with pytest.raises(ConfigError, match=re.escape("log_scalars needs an iteration")):
        Recorder(tmp_path / "y.rrd").log_scalars({"a": 1.0})
