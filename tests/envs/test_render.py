"""Top-down frames of the Gymnasium envs, and videos of them through Gymnasium's RecordVideo."""

import gymnasium
import imageio_ffmpeg
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pedsimkit  # noqa: F401  (registers pedsimkit/CrowdNav-v0)
from pedsimkit.envs.gym_env import CrowdNavEnv
from pedsimkit.envs.gym_vector import CrowdNavVectorEnv
from pedsimkit.viz.colors import ROBOT_COLOR, strategy_color

ENV_ID = "pedsimkit/CrowdNav-v0"


def _has_colour(frame, rgb):
    return bool(np.any(np.all(frame == np.array(rgb, np.uint8), axis=-1)))


def test_frame_shows_pedestrians_by_strategy_robot_and_maps():
    env = gymnasium.make(ENV_ID, scenario="random", behavior={"orca": 0.5, "sfm": 0.5}, render_mode="rgb_array")
    for seed in range(20):  # a scene with both strategies
        env.reset(seed=seed)
        state = env.unwrapped.world.state
        if len(set(state.pedestrians.strategy[0, state.pedestrians.valid[0]].tolist())) == 2:
            break
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (500, 400, 3)  # 400 px scene + one row of four 100 px maps
    scene = frame[:400]
    present = set(state.strategy_names)
    assert present == {"orca", "sfm"}
    for name in present:
        assert _has_colour(scene, strategy_color(name)), name
    assert _has_colour(scene, ROBOT_COLOR)
    assert not _has_colour(frame[400:], ROBOT_COLOR)  # the strip holds the maps, grey and red/blue
    plain = CrowdNavEnv(scenario="random", render_mode="rgb_array", render_maps=False, render_size=200)
    plain.reset(seed=2)
    assert plain.render().shape == (200, 200, 3)


def test_frames_follow_the_episode():
    env = CrowdNavEnv(scenario="circular", behavior="sfm", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(10):
        env.step(24)  # full speed ahead
    assert not np.array_equal(first, env.render())


def test_checker_with_rendering():
    env = gymnasium.make(ENV_ID, scenario="empty", render_mode="rgb_array")
    check_env(env.unwrapped)  # includes the render checks


def test_vector_render_gives_a_frame_per_sub_environment():
    envs = gymnasium.make_vec(ENV_ID, num_envs=3, scenario="circular", render_mode="rgb_array", render_size=120)
    envs.reset(seed=0)
    frames = envs.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    assert all(f.shape == (150, 120, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])  # different scenes


def test_bad_render_mode_and_human_without_display(monkeypatch):
    with pytest.raises(ValueError, match="render_mode"):
        CrowdNavEnv(render_mode="rgb")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(gymnasium.error.DependencyNotInstalled, match="display"):
        CrowdNavEnv(scenario="empty", render_mode="human")
    with pytest.raises(gymnasium.error.DependencyNotInstalled, match="display"):
        CrowdNavVectorEnv(num_envs=2, scenario="empty", render_mode="human")
    assert CrowdNavEnv(scenario="empty").metadata["render_modes"] == ["rgb_array"]


def _read_video(path):
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = list(reader)
    return meta, len(frames)


def test_record_video_writes_an_episode(tmp_path):
    env = gymnasium.make(ENV_ID, scenario="empty", max_episode_steps=8, render_mode="rgb_array", render_size=160)
    env = gymnasium.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda episode: episode == 0)
    env.reset(seed=0)
    truncated = False
    while not truncated:
        *_, truncated, _ = env.step(24)
    env.close()
    videos = sorted(tmp_path.glob("*.mp4"))
    assert len(videos) == 1
    meta, count = _read_video(videos[0])
    assert tuple(meta["size"]) == (160, 200)  # width, height
    assert count == 9  # the reset frame and eight steps


def test_vector_record_video(tmp_path):
    envs = CrowdNavVectorEnv(num_envs=2, scenario="empty", max_episode_steps=5, render_mode="rgb_array", render_size=96)
    envs = gymnasium.wrappers.vector.RecordVideo(envs, str(tmp_path), episode_trigger=lambda episode: episode == 0)
    envs.reset(seed=0)
    for _ in range(7):
        envs.step(np.array([24, 24]))
    envs.close()
    videos = sorted(tmp_path.glob("*.mp4"))
    assert videos
    meta, count = _read_video(videos[0])
    assert tuple(meta["size"]) == (192, 120)  # the two sub-environments side by side
    assert count == 6  # first episode of sub-environment 0: reset frame and five steps
