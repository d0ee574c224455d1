"""One episode as rendered frames (hpc_drake/frames.py) and `hpc-drake evaluate --frames`."""

from __future__ import annotations

import argparse
import json

import matplotlib.pyplot as plt
import numpy as np
import pytest

from hpc_drake import frames
from hpc_drake.rl import evaluate

WALK = "hpc_drake/WalkerWalk-v0"


def _evaluate(argv) -> int:
    parser = argparse.ArgumentParser()
    evaluate.add_arguments(parser)
    return evaluate.run(parser.parse_args([str(a) for a in argv]))


@pytest.mark.parametrize("every", [0, -0.5, float("nan"), float("inf"), "0.5"])
def test_a_bad_frame_interval_is_a_one_line_error(every):
    with pytest.raises(ValueError, match="positive number of seconds") as error:
        frames.frame_interval_steps(every, 20.0)
    assert "\n" not in str(error.value)


def test_the_interval_is_whole_env_steps_and_at_least_one():
    assert frames.frame_interval_steps(0.5, 20.0) == 10  # the arm: 50 ms steps
    assert frames.frame_interval_steps(0.25, 125.0) == 31  # the walker: 8 ms steps, 0.248 s
    assert frames.frame_interval_steps(0.001, 20.0) == 1


def test_frames_need_a_rendering_env(envs):
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        frames.record_frames(envs(WALK), lambda obs: np.zeros(6), seed=0, every=0.1)


def test_frames_are_taken_every_interval_up_to_the_cap(envs):
    """A frame at the reset and one every 0.1 s (12 walker steps of 8 ms: 0.096 s) while the
    zero-torque walker falls, the first `max_frames` only; the frames differ as it falls."""
    env = envs(WALK, render_mode="rgb_array")
    recorded = frames.record_frames(env, lambda obs: np.zeros(6), seed=0, every=0.1, max_frames=1000)
    count = 1 + recorded.steps // 12
    assert recorded.steps < 1000 and not recorded.truncated  # it fell
    np.testing.assert_allclose(recorded.times, np.arange(count) * 12 * 0.008)
    assert len(recorded.images) == count and all(i.shape == (480, 480, 3) for i in recorded.images)
    assert np.any(recorded.images[0] != recorded.images[-1])
    capped = frames.record_frames(env, lambda obs: np.zeros(6), seed=0, every=0.1, max_frames=3)
    assert len(capped.images) == 3 and capped.steps == recorded.steps
    for a, b in zip(capped.images, recorded.images):
        np.testing.assert_array_equal(a, b)  # the same episode, the same frames


def _red_share(path) -> float:
    rgb = plt.imread(path)[..., :3]
    return float(np.mean((rgb[..., 0] > 0.9) & (rgb[..., 1] < 0.1) & (rgb[..., 2] < 0.1)))


@pytest.mark.parametrize("columns", [2, 8])
def test_save_frames_lays_out_rows_and_draws_every_frame(tmp_path, columns):
    """Five red frames in rows of `columns`: with two, three rows (a figure taller than it is
    wide); in either layout the frames cover a good part of the figure (a grid whose axes were
    laid out but never drawn on is white but for its titles)."""
    images = [np.tile(np.array([255, 0, 0], np.uint8), (48, 48, 1)) for _ in range(5)]
    recorded = frames.RecordedFrames([0.5 * k for k in range(5)], images, 10, 0.0, {}, False)
    path = tmp_path / "f.png"
    frames.save_frames(recorded, path, "five", columns=columns)
    height, width = plt.imread(path).shape[:2]
    assert (height > 1.2 * width) if columns == 2 else (width > 3 * height)
    assert _red_share(path) > 0.25


def test_save_frame_rows_draws_every_frame(tmp_path):
    red = frames.RecordedFrames([0.0, 0.5], [np.tile(np.array([255, 0, 0], np.uint8), (48, 48, 1))] * 2,
                                10, 0.0, {}, False)
    path = tmp_path / "rows.png"
    frames.save_frame_rows([("a", red), ("b", red)], path)
    assert _red_share(path) > 0.25


def test_evaluate_renders_episode_0(tmp_path):
    """`--frames`: the evaluation's episode 0, a frame every 0.5 s (10 arm steps), in a PNG."""
    out, result = tmp_path / "frames.png", tmp_path / "eval.json"
    assert _evaluate(["training/checkpoints/picking", "--episodes", 1, "--seed", 100000, "--frames", out,
                      "--json", result, "--quiet"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    length = json.loads(result.read_text())["mean_length"]
    frame_count = 1 + int(length) // 10
    height, width = plt.imread(out).shape[:2]
    assert frame_count <= frames.MAX_COLUMNS and width > 3 * height  # one row of frames


def test_evaluate_a_bad_frame_interval_is_one_line_before_any_episode(tmp_path, capsys):
    out = tmp_path / "frames.png"
    assert _evaluate(["training/checkpoints/picking", "--frames", out, "--frame-every", 0]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "positive number of seconds" in err, err
    assert not out.exists()


def test_frame_rows_of_two_policies(tmp_path, capsys):
    """`python -m hpc_drake.frames`: a row per checkpoint, each its episode 0's first frames,
    labelled with the task, the outcome and (locomotion) the speed."""
    out = tmp_path / "rows.png"
    assert frames.main(["training/checkpoints/picking", "training/checkpoints/grasping", "--out", str(out),
                        "--every", "0.5", "--columns", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("picking (training/checkpoints/picking): return ") and "(success)" in lines[0]
    assert lines[1].startswith("grasping (training/checkpoints/grasping): return ")
    height, width = plt.imread(out).shape[:2]
    assert 0.8 * width < 2 * height < 1.5 * width  # two rows of three 4:3 frames and their labels


@pytest.mark.parametrize("argv, match", [
    (["training/checkpoints/no_such_task"], "does not exist"),
    (["training/checkpoints/picking", "--columns", "0"], "--columns must be at least 1"),
    (["training/checkpoints/picking", "--every", "-1"], "positive number of seconds"),
])
def test_frame_rows_bad_input_is_one_line(tmp_path, capsys, argv, match):
    out = tmp_path / "rows.png"
    assert frames.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert not out.exists()


def test_the_recorder_wraps_any_loop_and_says_when_nothing_was_recorded(envs):
    env = envs(WALK, render_mode="rgb_array")
    recorder = frames.FrameRecorder(env, every=0.1)
    with pytest.raises(ValueError, match="reset the FrameRecorder first"):
        recorder.recorded()
    recorder.reset(seed=0)
    for _ in range(25):  # a loop of the caller's own: two intervals of 12 steps, then one step
        recorder.step(np.zeros(6))
    recorded = recorder.recorded()
    assert recorded.steps == 25 and len(recorded.images) == 3 and recorded.mean_x_velocity is not None
