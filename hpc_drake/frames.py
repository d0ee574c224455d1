"""One episode as a grid of rendered frames (`hpc-drake evaluate CHECKPOINT --frames PNG`).

Any env made with render_mode='rgb_array' (the arm's tasks, the humanoid, the walker, the
half-cheetah) is run for one episode under a policy, and env.render() is kept every `every`
seconds of simulated time (a whole number of env steps: the env's `policy_period`, or
1 / metadata['render_fps']), up to MAX_FRAMES (the first ones: the episode's length is not known while it runs). The frames
are laid out MAX_COLUMNS to a row, each labelled with its time, so a gait or a grasp can be
read off one image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAX_FRAMES = 40
MAX_COLUMNS = 8


@dataclass
class RecordedFrames:
    """One episode as `record_frames` ran it."""

    times: list[float]  # s, of each frame
    images: list[np.ndarray]  # (H, W, 3) uint8 each
    steps: int
    episode_return: float
    info: dict  # the last step's
    truncated: bool


def frame_interval_steps(every: float, steps_per_second: float) -> int:
    """Env steps between frames: `every` seconds at the env's step rate, at least one."""
    if not (isinstance(every, (int, float)) and math.isfinite(every) and every > 0):
        raise ValueError(f"the frame interval must be a positive number of seconds, got {every!r}")
    return max(1, round(every * steps_per_second))


def record_frames(env, policy, seed: int, every: float, max_frames: int = MAX_FRAMES) -> RecordedFrames:
    """Run one episode (reset with `seed`, action = policy(obs)), keeping a frame at the reset
    and every `every` seconds after it, at most `max_frames`."""
    base = env.unwrapped
    if base.render_mode != "rgb_array":
        raise ValueError(f"frames need an env made with render_mode='rgb_array', got {base.render_mode!r}")
    # the env's own step when it says (render_fps is rounded to a whole number)
    period = getattr(base, "policy_period", None) or 1.0 / float(base.metadata["render_fps"])
    interval = frame_interval_steps(every, 1.0 / period)
    obs, info = env.reset(seed=seed)
    times, images = [0.0], [env.render()]
    steps, total, terminated, truncated = 0, 0.0, False, False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps, total = steps + 1, total + float(reward)
        if steps % interval == 0 and len(images) < max_frames:
            times.append(steps * period)
            images.append(env.render())
    return RecordedFrames(times, images, steps, total, info, bool(truncated))


def save_frames(recorded: RecordedFrames, path, title: str, columns: int = MAX_COLUMNS) -> None:
    """The frames in rows of `columns`, each titled with its time; `title` over them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hpc_drake.rl.publish import save_figure

    n = len(recorded.images)
    cols = min(columns, n)
    rows = math.ceil(n / cols)
    height, width = recorded.images[0].shape[:2]
    panel = 2.0  # inches a frame's width
    fig, axes = plt.subplots(rows, cols, figsize=(panel * cols, panel * height / width * rows + 0.5),
                             squeeze=False, layout="constrained")
    for ax in axes.flat:
        ax.axis("off")
    for ax, t, image in zip(axes.flat, recorded.times, recorded.images):
        ax.imshow(image)
        ax.set_title(f"{t:.2f} s", fontsize=8)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, Path(path))
