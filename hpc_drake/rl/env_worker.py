"""The training env in a process of its own, so that its step runs while the learner updates.

`[train] overlap = true` (rl/trainer.py): each env step is sent to the worker (`step_async`),
the step's gradient updates run meanwhile in the trainer's process, and the transition is
collected after them (`step_wait`). On two cores the env and the learner then run side by
side instead of in turn. The schedule is deterministic: the action of step t comes from the
policy after the updates of step t - 1, as without overlap, but the updates of step t sample
the replay buffer before transition t is in it (one transition later than without overlap).
So an overlapped run is reproducible and resumes exactly, and differs from the sequential run
of the same seed by that lag.

`EnvWorker` runs the env in a spawned process (a fresh interpreter: no torch or Drake state is
inherited) behind a pipe; `InlineEnv` is the same interface in-process (step_async only stores
the action), what the tests compare it with: both give the same run bit for bit. Only what the
trainer calls crosses the pipe: reset, step, close and the two spaces. A spawned process
imports the caller's main module again: a script that trains with overlap needs the usual
`if __name__ == "__main__":` guard (`hpc-drake train` has it).

Measured (benchmarks/overlap_speed.py, two idle cores, 3000 steps after a 1000-step warm-up):
picking's meta-SAC 72.0 -> 86.1 env steps/s (1.20x), reaching's SAC 84.6 -> 99.1 (1.17x). The
gain is bounded by the env's share of a step: picking updates every other step (0.5 updates
per step, about 15 ms each), so only those steps hide the env (about 5 ms). A sweep that
already runs a trial per core gains nothing from it: it is for a run that has both cores.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback


def _serve(connection, env_id: str, kwargs: dict) -> None:
    """The worker's loop: make the env, then answer (command, argument) messages until close."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from hpc_drake.rl.envutil import make_env

    try:
        env = make_env(env_id, kwargs)
        connection.send(("ok", (env.observation_space, env.action_space)))
    except BaseException as error:  # noqa: BLE001  (reported to the trainer, which raises it)
        connection.send(("error", f"{type(error).__name__}: {error}"))
        return
    while True:
        command, argument = connection.recv()
        try:
            if command == "reset":
                result = env.reset(seed=argument)
            elif command == "step":
                result = env.step(argument)
            elif command == "close":
                env.close()
                connection.send(("ok", None))
                return
            else:
                raise ValueError(f"unknown command {command!r}")
            connection.send(("ok", result))
        except BaseException as error:  # noqa: BLE001
            connection.send(("error", f"{type(error).__name__}: {error}\n{traceback.format_exc()}"))


class EnvWorker:
    """make_env(env_id, kwargs) in a spawned process: reset / step / close, and step_async +
    step_wait to let the caller work while the env steps."""

    def __init__(self, env_id: str, kwargs: dict | None = None):
        self.env_id = env_id
        context = mp.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child, env_id, dict(kwargs or {})), daemon=True,
                                        name=f"env worker {env_id}")
        self._process.start()
        child.close()
        self._pending = False
        self.observation_space, self.action_space = self._receive()

    def _receive(self):
        try:
            status, value = self._connection.recv()
        except EOFError:
            self._process.join(timeout=5)
            raise RuntimeError(f"the env worker of {self.env_id} died (exit code {self._process.exitcode}; a script that "
                               f"trains with overlap needs an `if __name__ == \"__main__\":` guard)") from None
        if status == "error":
            raise RuntimeError(f"the env worker of {self.env_id}: {value}")
        return value

    def reset(self, *, seed: int | None = None):
        self._check_idle("reset")
        self._connection.send(("reset", seed))
        return self._receive()

    def step_async(self, action) -> None:
        self._check_idle("step")
        self._connection.send(("step", action))
        self._pending = True

    def step_wait(self):
        if not self._pending:
            raise RuntimeError("step_wait without step_async")
        self._pending = False
        return self._receive()

    def step(self, action):
        self.step_async(action)
        return self.step_wait()

    def _check_idle(self, what: str) -> None:
        if self._pending:
            raise RuntimeError(f"{what} while a step is under way: call step_wait first")

    def close(self) -> None:
        if self._process is None:
            return
        try:
            if self._process.is_alive():
                if self._pending:
                    self.step_wait()
                self._connection.send(("close", None))
                self._receive()
        except (RuntimeError, OSError, EOFError):
            pass  # a dead worker has nothing left to close
        finally:
            self._process.join(timeout=10)
            if self._process.is_alive():
                self._process.kill()
            self._connection.close()
            self._process = None


class InlineEnv:
    """EnvWorker's interface over an env in this process (step_async stores the action,
    step_wait steps): the same run as EnvWorker, without a process (tests, debugging)."""

    def __init__(self, env):
        self.env = env
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self._action = None

    def reset(self, *, seed: int | None = None):
        return self.env.reset(seed=seed)

    def step_async(self, action) -> None:
        if self._action is not None:
            raise RuntimeError("step while a step is under way: call step_wait first")
        self._action = action

    def step_wait(self):
        if self._action is None:
            raise RuntimeError("step_wait without step_async")
        action, self._action = self._action, None
        return self.env.step(action)

    def step(self, action):
        self.step_async(action)
        return self.step_wait()

    def close(self) -> None:
        self.env.close()
