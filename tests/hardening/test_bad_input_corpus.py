"""A bad-input corpus, property-based: every damaged input ends in a pedsimkit error, never a traceback.

Kinds: scenario files (mutated YAML), training configs (mutated), CLI argument lists, checkpoints
(truncated at random offsets, bytes flipped), datasets (same), ROS bags (same). The number of
examples per kind is set below (``EXAMPLES``); the closing note of the hardening issue reports them.
"""

from __future__ import annotations

import contextlib
import copy
import io
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pedsimkit.core.scenario_file import parse_scenario
from pedsimkit.errors import PedsimkitError

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = {"scenario": 300, "config": 200, "cli": 120, "checkpoint": 80, "dataset": 80, "bag": 40}

VALID_SCENARIO = {
    "dt": 0.1,
    "obstacles": [[[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]],
    "circles": [{"center": [6.0, 6.0], "radius": 0.5}],
    "pedestrians": [
        {"position": [-4.0, 0.0], "goal": [4.0, 0.0], "behavior": "orca"},
        {"position": [4.0, 0.5], "goal": [-4.0, 0.5], "behavior": "sfm", "on_goal": "return"},
    ],
    "robots": [{"position": [0.0, -4.0], "goal": [0.0, 4.0], "heading": 1.5708}],
    "behaviors": {"orca": {"neighbor_dist": 10.0, "time_horizon": 5.0}},
}

JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.floats(-20, 20), max_size=4),
    st.just({}),
    st.just([[0, 0], [1, 1]]),
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, (*prefix, i))


@st.composite
def mutated(draw, base):
    """``base`` with 1-3 random edits: a value replaced by junk, a key deleted, or an unknown key added."""
    data = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(data) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = data
        for part in path[:-1]:
            parent = parent[part]
        action = draw(st.sampled_from(["replace", "delete", "extra"]))
        # Copies: st.just() hands out one shared object, and editing it in place could make a cycle.
        if action == "replace":
            parent[path[-1]] = copy.deepcopy(draw(JUNK))
        elif action == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = copy.deepcopy(draw(JUNK))
    return data


def _build_world(data, source):
    from pedsimkit.core.world import World, WorldConfig

    scene, dt = parse_scenario(data, source)
    world = World([scene], WorldConfig(dt=dt))
    for _ in range(3):
        world.step()


@settings(max_examples=EXAMPLES["scenario"], deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(mutated(VALID_SCENARIO))
def test_scenario_files(data):
    try:
        _build_world(data, "fuzz.yaml")
    except PedsimkitError as exc:
        message = str(exc)
        assert "\n" not in message and message.strip()
        assert message.startswith("fuzz") or "behavior" in message or "unknown" in message


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.text(max_size=200))
def test_scenario_file_raw_text(text):
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return
    with contextlib.suppress(PedsimkitError):
        _build_world(data, "raw.yaml")


SMOKE = yaml.safe_load((REPO / "configs" / "smoke.yaml").read_text())


@settings(max_examples=EXAMPLES["config"], deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(mutated(SMOKE))
def test_training_configs(tmp_path_factory, data):
    from pedsimkit.policies.config import load_train_config

    path = tmp_path_factory.mktemp("cfg") / "c.yaml"
    path.write_text(yaml.safe_dump(data))
    try:
        load_train_config(path)
    except PedsimkitError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)


COMMANDS = [
    "simulate",
    "evaluate",
    "train",
    "export",
    "plugins",
    "import-bag",
    "convert-trajectories",
    "validate",
    "view",
]
ARGS = st.lists(
    st.one_of(
        st.sampled_from(
            [
                "--steps",
                "--scenario",
                "--behavior",
                "--episodes",
                "--seed",
                "--out",
                "--json",
                "-x",
                "--kind",
                "orca",
                "random",
                "nope",
                "-1",
                "0",
                "1e9",
                "nan",
                "/nonexistent/x.yaml",
                "configs/smoke.yaml",
                "--iterations",
                "--batch",
                "--rate",
                "--list",
            ]
        ),
        st.text(alphabet="abc-_./0123", max_size=6),
    ),
    max_size=6,
)


@settings(max_examples=EXAMPLES["cli"], deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.sampled_from(COMMANDS), ARGS)
def test_cli_arguments(command, args):
    from pedsimkit.cli.main import main

    if command in ("train", "view") and args and not any(a.startswith("/nonexistent") or a == "nope" for a in args):
        args = ["/nonexistent/x.yaml", *args]  # never start a real training run or a viewer from the fuzzer
    if command == "simulate":
        args = [*args, "--steps", "2"]
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main([command, *args])
    assert code in (0, 2, 130), (command, args, err.getvalue())
    if code == 2:
        lines = [line for line in err.getvalue().splitlines() if line.strip()]
        assert lines and lines[-1].startswith("error: "), err.getvalue()


def _damage(blob: bytes, data) -> bytes:
    kind = data.draw(st.sampled_from(["truncate", "flip", "zero"]))
    if kind == "truncate":
        return blob[: data.draw(st.integers(0, max(0, len(blob) - 1)))]
    out = bytearray(blob)
    for _ in range(data.draw(st.integers(1, 8))):
        i = data.draw(st.integers(0, len(out) - 1))
        out[i] = (out[i] ^ data.draw(st.integers(1, 255))) if kind == "flip" else 0
    return bytes(out)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> bytes:
    from pedsimkit.policies.config import load_train_config
    from pedsimkit.policies.trainer import train

    run = tmp_path_factory.mktemp("run")
    cfg = load_train_config(
        REPO / "configs" / "smoke.yaml",
        {
            "runner.iterations": 1,
            "algorithm.num_learning_epochs": 1,
            "runner.transitions_per_update": 64,
            "logging.progress_bar": False,
            "logging.tensorboard": False,
            "env.groups": [{"scenario": "empty", "behavior": "static", "count": 2}],
        },
    )
    train(cfg, run / "r")
    return (run / "r" / "policy.pt").read_bytes()


@settings(max_examples=EXAMPLES["checkpoint"], deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.data())
def test_damaged_checkpoints(tmp_path_factory, checkpoint, data):
    from pedsimkit.policies.ppo_policy import load_policy

    path = tmp_path_factory.mktemp("ck") / "policy.pt"
    damaged = _damage(checkpoint, data)
    path.write_bytes(damaged)
    try:
        loaded = load_policy(path)
    except PedsimkitError as exc:
        assert str(path) in str(exc)
        return
    # A flip that lands in a tensor's payload still loads: it must still act without crashing.
    obs = {k: np.zeros((2, *loaded.shapes[k]), np.float32) for k in loaded.groups}
    loaded.actions(obs)


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[bytes, bytes]:
    """A real SPENCER ROS1 bag written with rosbags, and the dataset imported from it."""

    from testsupport.bags import spencer_texts, write_scenario

    from pedsimkit.io import ImportOptions, import_bag

    folder = tmp_path_factory.mktemp("rec")
    write_scenario(folder / "s.bag", "ros1", spencer_texts(None))
    dataset = import_bag([folder / "s.bag"], ImportOptions(rate_hz=10)).dataset.save(folder / "d.npz")
    return (folder / "s.bag").read_bytes(), Path(dataset).read_bytes()


@settings(max_examples=EXAMPLES["bag"], deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.data())
def test_damaged_bags(tmp_path_factory, recording, data):
    from pedsimkit.io import ImportOptions, import_bag

    folder = tmp_path_factory.mktemp("bd")
    bag = folder / "s.bag"
    bag.write_bytes(_damage(recording[0], data))
    try:
        result = import_bag([bag], ImportOptions(rate_hz=10))
        result.dataset.save(folder / "d.npz")
    except PedsimkitError as exc:
        assert "\n" not in str(exc)
        assert not (folder / "d.npz").exists()


@settings(max_examples=EXAMPLES["dataset"], deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.data())
def test_damaged_datasets(tmp_path_factory, recording, data):
    from pedsimkit.io import load_dataset

    path = tmp_path_factory.mktemp("dd") / "d.npz"
    path.write_bytes(_damage(recording[1], data))
    try:
        load_dataset(path)
    except PedsimkitError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
