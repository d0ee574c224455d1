"""One episode as a grid of rendered frames (`hpc-drake evaluate CHECKPOINT --frames PNG`).

Any env made with render_mode='rgb_array' (the arm's tasks, the humanoid, the walker, the
half-cheetah) is run for one episode under a policy (`FrameRecorder`, a wrapper, under any
loop; `record_frames`, its own), and env.render() is kept every `every` seconds of simulated
time (a whole number of env steps: the env's `policy_period`, or 1 / metadata['render_fps']),
up to MAX_FRAMES (the first ones: the episode's length is not known while it runs). The
frames are laid out MAX_COLUMNS to a row, each labelled with its time, so a gait or a grasp
can be read off one image.

Several policies side by side, a row each (their episode 0, the first frames), e.g. the
gaits a jog is composed from against the jog:

    python -m hpc_drake.frames CHECKPOINT [CHECKPOINT ...] --out PNG [--every 1.0]
        [--seed 100000] [--columns 8]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

MAX_FRAMES = 40
MAX_COLUMNS = 8


@dataclass
class RecordedFrames:
    """One episode as a FrameRecorder saw it."""

    times: list[float]  # s, of each frame
    images: list[np.ndarray]  # (H, W, 3) uint8 each
    steps: int
    episode_return: float
    info: dict  # the last step's
    truncated: bool
    mean_x_velocity: float | None = None  # m/s over the episode, for envs whose info has x_velocity


def frame_interval_steps(every: float, steps_per_second: float) -> int:
    """Env steps between frames: `every` seconds at the env's step rate, at least one."""
    if not (isinstance(every, (int, float)) and math.isfinite(every) and every > 0):
        raise ValueError(f"the frame interval must be a positive number of seconds, got {every!r}")
    return max(1, round(every * steps_per_second))


class FrameRecorder(gym.Wrapper):
    """Keeps env.render() at each reset and every `every` seconds of env steps after it, at most
    `max_frames` an episode, with the episode's steps, return and forward speed: wrap an env
    made with render_mode='rgb_array', run an episode through the wrapper by any loop, then
    read `recorded()`."""

    def __init__(self, env, every: float, max_frames: int = MAX_FRAMES):
        super().__init__(env)
        base = env.unwrapped
        if base.render_mode != "rgb_array":
            raise ValueError(f"frames need an env made with render_mode='rgb_array', got {base.render_mode!r}")
        # the env's own step when it says (render_fps is rounded to a whole number)
        self.period = getattr(base, "policy_period", None) or 1.0 / float(base.metadata["render_fps"])
        self.interval = frame_interval_steps(every, 1.0 / self.period)
        self.max_frames = max_frames
        self._episode = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._episode = RecordedFrames([0.0], [self.env.render()], 0, 0.0, info, False)
        self._velocities = []
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        e = self._episode
        e.steps, e.episode_return, e.info, e.truncated = e.steps + 1, e.episode_return + float(reward), info, bool(truncated)
        if "x_velocity" in info:
            self._velocities.append(float(info["x_velocity"]))
        if e.steps % self.interval == 0 and len(e.images) < self.max_frames:
            e.times.append(e.steps * self.period)
            e.images.append(self.env.render())
        return obs, reward, terminated, truncated, info

    def recorded(self) -> RecordedFrames:
        """The episode since the last reset (its frames so far)."""
        if self._episode is None:
            raise ValueError("no episode recorded: reset the FrameRecorder first")
        self._episode.mean_x_velocity = float(np.mean(self._velocities)) if self._velocities else None
        return self._episode


def record_frames(env, policy, seed: int, every: float, max_frames: int = MAX_FRAMES) -> RecordedFrames:
    """Run one episode (reset with `seed`, action = policy(obs)), keeping a frame at the reset
    and every `every` seconds after it, at most `max_frames`."""
    recorder = FrameRecorder(env, every, max_frames)
    obs, _ = recorder.reset(seed=seed)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = recorder.step(policy(obs))
    return recorder.recorded()


def _show(axes, times, images) -> None:
    """Each image on an axis of its own, titled with its time; the axes left over stay blank."""
    axes = list(axes)  # an array's .flat is an iterator: the second loop would find it spent
    for ax in axes:
        ax.axis("off")
    for ax, t, image in zip(axes, times, images):
        ax.imshow(image)
        ax.set_title(f"{t:.2f} s", fontsize=8)


def save_frames(recorded: RecordedFrames, path, title: str, columns: int = MAX_COLUMNS) -> None:
    """The frames in rows of `columns`, each titled with its time; `title` over them."""
    from hpc_drake.rl.publish import pyplot, save_figure

    n = len(recorded.images)
    cols = min(columns, n)
    rows = math.ceil(n / cols)
    height, width = recorded.images[0].shape[:2]
    panel = 2.0  # inches a frame's width
    fig, axes = pyplot().subplots(rows, cols, figsize=(panel * cols, panel * height / width * rows + 0.5),
                                   squeeze=False, layout="constrained")
    _show(axes.flat, recorded.times, recorded.images)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, Path(path))


def save_frame_rows(rows: list[tuple[str, RecordedFrames]], path, columns: int = MAX_COLUMNS) -> None:
    """One row per (label, recorded episode): its first `columns` frames, the label over them."""
    from hpc_drake.rl.publish import pyplot, save_figure

    cols = min(columns, max(len(r.images) for _, r in rows))
    height, width = rows[0][1].images[0].shape[:2]
    panel = 2.0
    fig = pyplot().figure(figsize=(panel * cols, (panel * height / width + 0.45) * len(rows)), layout="constrained")
    for subfig, (label, recorded) in zip(np.atleast_1d(fig.subfigures(len(rows), 1)), rows):
        _show(subfig.subplots(1, cols, squeeze=False)[0], recorded.times, recorded.images)
        subfig.suptitle(label, fontsize=10, x=0.01, ha="left")
    save_figure(fig, Path(path))


def episode_label(name: str, recorded: RecordedFrames) -> str:
    """'name: 1.54 m/s, return 2217.6 over 1000 steps (time limit)': the outcome as the
    evaluations count it (rl.evaluate.episode_outcome)."""
    from hpc_drake.rl.evaluate import episode_outcome

    outcome = episode_outcome(recorded.info, recorded.truncated)
    speed = "" if recorded.mean_x_velocity is None else f"{recorded.mean_x_velocity:.2f} m/s, "
    return f"{name}: {speed}return {recorded.episode_return:.1f} over {recorded.steps} steps ({outcome})"


def main(argv=None) -> int:
    import argparse
    import sys

    from hpc_drake.rl.evaluate import check_writable, checkpoint_policy, load_checkpoint_and_env

    parser = argparse.ArgumentParser(prog="python -m hpc_drake.frames", description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", metavar="CHECKPOINT", help="policy directories, a row each")
    parser.add_argument("--out", required=True, metavar="PNG")
    parser.add_argument("--every", type=float, default=1.0, metavar="SECONDS", help="between frames (default 1.0)")
    parser.add_argument("--seed", type=int, default=100000, help="the episode's reset seed (default 100000)")
    parser.add_argument("--columns", type=int, default=MAX_COLUMNS, help="frames a row (default 8)")
    args = parser.parse_args(argv)
    try:  # every input before the first episode
        frame_interval_steps(args.every, 1.0)
        if args.columns < 1:
            raise ValueError(f"--columns must be at least 1, got {args.columns}")
        check_writable(args.out, "--out")
        loaded = [load_checkpoint_and_env(c, "rgb_array") for c in args.checkpoints]
    except ValueError as e:  # CheckpointError, bad env kwargs, bad arguments
        print(f"python -m hpc_drake.frames: error: {e}", file=sys.stderr)
        return 2
    rows = []
    for directory, (module, metadata, env) in zip(args.checkpoints, loaded):
        try:
            recorded = record_frames(env, checkpoint_policy(module, metadata, env), args.seed, args.every,
                                     max_frames=args.columns)
        finally:
            env.close()
        rows.append((episode_label(f"{metadata['task']} ({directory})", recorded), recorded))
        print(rows[-1][0], flush=True)
    save_frame_rows(rows, args.out, args.columns)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
