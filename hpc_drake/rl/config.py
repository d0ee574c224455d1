"""Training configs: one TOML file per experiment -> typed dataclasses.

    [env]                        # the environment, made with gymnasium.make(id, **kwargs)
    id = "Pendulum-v1"
    kwargs = {}                  # e.g. { mode = "meta", primitives = "scripted" }
    eval_kwargs = {}             # merged over kwargs for the evaluation env

    [algo]
    name = "sac"                 # "sac" (primitives) | "meta_sac" (meta-policies) | "composenet" (baseline)
                                 # | "hpc_aux" (weights + a trainable auxiliary primitive, rl/composed_sac.py)
    ...                          # SACConfig / MetaSACConfig / ComposeNetConfig fields (rl/sac.py,
                                 # rl/meta_sac.py, baselines/composenet_sac.py)

    [train]                      # TrainConfig below
    total_steps = 20000

Every field is checked: an unknown field, a missing required one or a wrong type stops
with ConfigError naming the file, the table and the field.
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

from hpc_drake.baselines.composenet_sac import ComposeNetConfig
from hpc_drake.rl.composed_sac import ComposedSACConfig
from hpc_drake.rl.meta_sac import MetaSACConfig
from hpc_drake.rl.sac import SACConfig
from hpc_drake.systems.tree import SCRIPTED

ALGORITHMS: dict[str, type] = {"sac": SACConfig, "meta_sac": MetaSACConfig, "composenet": ComposeNetConfig,
                               "hpc_aux": ComposedSACConfig}


class ConfigError(ValueError):
    """A training config that cannot be used (the message names file and field)."""


@dataclass
class EnvConfig:
    id: str
    kwargs: dict = field(default_factory=dict)
    eval_kwargs: dict = field(default_factory=dict)


@dataclass
class TrainConfig:
    total_steps: int = 100_000  # env steps
    seed: int = 0
    eval_every: int = 10_000  # env steps between evaluations; 0: only at the end
    eval_episodes: int = 10  # 0: no evaluation
    eval_seed: int = 0  # evaluation episode k resets with seed eval_seed + k
    checkpoint_every: int = 10_000  # env steps between training checkpoints; 0: only at the end
    out_dir: str | None = None  # None: runs/<config file stem>
    torch_threads: int = 1  # 1 keeps runs bit-reproducible
    progress: bool = True  # tqdm bar (only shown on a terminal)
    tensorboard: bool = True  # only used when the tensorboard package is installed
    # the training env in a process of its own, stepping while the learner updates
    # (rl/env_worker.py: a deterministic schedule, the updates one transition behind)
    overlap: bool = False

    def __post_init__(self):
        for name in ("total_steps", "eval_every", "eval_episodes", "eval_seed", "checkpoint_every", "seed"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.torch_threads < 1:
            raise ValueError(f"torch_threads must be >= 1, got {self.torch_threads}")


@dataclass
class ExperimentConfig:
    env: EnvConfig
    algo_name: str
    algo: SACConfig
    train: TrainConfig
    name: str = "experiment"  # the config file's stem
    path: str | None = None  # where it was read from

    def to_dict(self) -> dict:
        """The TOML tables as plain data (what a checkpoint records)."""
        return {
            "env": dataclasses.asdict(self.env),
            "algo": {"name": self.algo_name, **dataclasses.asdict(self.algo)},
            "train": dataclasses.asdict(self.train),
        }

    @property
    def eval_env_kwargs(self) -> dict:
        return {**self.env.kwargs, **self.env.eval_kwargs}


def field_default(table: str, algo_name: str | None, key: str):
    """The default this code gives field `key` of `table` ("env", "algo", "train"; the [algo]
    fields are those of `algo_name`'s dataclass), or None when it has none: a run saved before a
    field existed ran with what its default does now."""
    cls = {"env": EnvConfig, "train": TrainConfig}.get(table) or ALGORITHMS.get(algo_name)
    for f in dataclasses.fields(cls) if cls is not None else ():
        if f.name == key:
            if f.default is not dataclasses.MISSING:
                return f.default
            if f.default_factory is not dataclasses.MISSING:
                return f.default_factory()
    return None


def load_config(path) -> ExperimentConfig:
    """Read and check a TOML training config."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    return config_from_dict(data, source=str(path), name=path.stem)


def config_from_dict(data: dict, *, source: str = "<config>", name: str = "experiment") -> ExperimentConfig:
    unknown = set(data) - {"env", "algo", "train"}
    if unknown:
        raise ConfigError(f"{source}: unknown table(s) {sorted(unknown)}; expected [env], [algo], [train]")
    for table in ("env", "algo"):
        if table not in data:
            raise ConfigError(f"{source}: missing table [{table}]")
    algo = dict(data["algo"])
    algo_name = algo.pop("name", None)
    if algo_name not in ALGORITHMS:
        raise ConfigError(f"{source}: [algo] name must be one of {list(ALGORITHMS)}, got {algo_name!r}")
    return ExperimentConfig(
        env=_build(EnvConfig, data["env"], "env", source),
        algo_name=algo_name,
        algo=_build(ALGORITHMS[algo_name], algo, "algo", source),
        train=_build(TrainConfig, data.get("train", {}), "train", source),
        name=name,
        path=source,
    )


def check_config(config: ExperimentConfig) -> None:
    """The checks across fields that `train` makes before it builds anything, for a sweep to
    make on every trial's config before Ray starts: the evaluation seeds below the training
    ones, the normaliser's warm-up, the algorithm fitting the env, the env's keywords."""
    from hpc_drake.rl.evaluate import HELD_OUT_SEEDS

    train, algo = config.train, config.algo
    if train.eval_episodes and train.eval_seed + train.eval_episodes > HELD_OUT_SEEDS:
        raise ConfigError(f"{config.path}: [train] eval_seed + eval_episodes must be <= 2**30 (held-out seeds)")
    if algo.normalize_obs and algo.warmup_steps == 0:
        raise ConfigError(f"{config.path}: [algo] normalize_obs needs warmup_steps > 0 (its statistics come from "
                          f"the warm-up)")
    check_env_id(config.env.id, f"{config.path}: [env] id")
    check_algo_fits_env(config)
    check_env_kwargs(config.env.id, config.env.kwargs, f"{config.path}: [env] kwargs")
    check_env_kwargs(config.env.id, config.eval_env_kwargs, f"{config.path}: [env] eval_kwargs")


def check_env_id(env_id: str, where: str) -> None:
    """That gymnasium knows `env_id` (this package's ids register on import). An id of the form
    "module:Name-v0" registers when gymnasium.make imports its module, so it is left to that;
    any other unknown id is a ConfigError naming `where`, before a run directory or Ray exists."""
    import gymnasium as gym

    if env_id.startswith("hpc_drake/"):
        import hpc_drake.envs  # noqa: F401  (registers the ids)
    if env_id in gym.registry or ":" in env_id:
        return
    try:
        gym.spec(env_id)
    except gym.error.Error as error:
        raise ConfigError(f"{where}: {env_id!r} is not a registered env ({error})") from None


def check_env_kwargs(env_id: str, kwargs: dict, where: str) -> None:
    """That gymnasium.make(env_id, **kwargs) would pass every keyword to a parameter of the
    env (a misspelt one otherwise surfaces as a TypeError traceback from inside gymnasium).
    Ids not registered yet ("module:Name-v0", which register when made; check_env_id refuses the
    others) are left to gymnasium.make. ConfigError names `where`."""
    import inspect

    import gymnasium as gym

    if env_id.startswith("hpc_drake/"):
        import hpc_drake.envs  # noqa: F401  (registers the ids)
    if env_id not in gym.registry:
        return
    spec = gym.spec(env_id)
    creator = spec.entry_point
    if isinstance(creator, str):
        creator = gym.envs.registration.load_env_creator(creator)
    consumed = set(inspect.signature(gym.make).parameters) - {"id", "kwargs", "render_mode"}
    given = {k: v for k, v in {**spec.kwargs, **kwargs}.items() if k not in consumed}
    try:
        inspect.signature(creator).bind(**given)
    except TypeError as error:
        accepted = [name for name in inspect.signature(creator).parameters if name != "self"]
        raise ConfigError(f"{where}: {error} (env {env_id} takes {accepted})") from None
    except ValueError:  # a builtin without a signature: nothing to check
        return


def check_algo_fits_env(config: ExperimentConfig) -> None:
    """meta_sac outputs weights over a compound task's primitives: on an hpc_drake env that is
    mode = "meta". In flat mode its weights would be taken for the arm's action. hpc_aux sends
    the composed action itself: mode = "flat", on a compound hpc_drake task (its primitives
    level-1 skills, the `primitives` table naming children of it, their checkpoints there)."""
    mode = config.env.kwargs.get("mode", "flat")
    if config.algo_name == "hpc_aux":
        _check_hpc_aux(config, mode)
    if config.algo_name == "meta_sac" and config.env.id.startswith("hpc_drake/") and mode != "meta":
        raise ConfigError(f"{config.path}: [algo] name = \"meta_sac\" trains weights over a task's primitives, "
                          f"but [env] {config.env.id} has mode = {mode!r} (its action is the arm's): set "
                          f"[env] kwargs mode = \"meta\", or [algo] name = \"sac\" for a flat policy")


def _check_hpc_aux(config: ExperimentConfig, mode: str) -> None:
    from hpc_drake.checkpoints import METADATA_FILE, WEIGHTS_FILE
    from hpc_drake.envs import ENV_IDS
    from hpc_drake.rl.composed_sac import check_composed_task
    from hpc_drake.tasks.spec import get_task

    task = ENV_IDS.get(config.env.id)
    if task is None:
        raise ConfigError(f"{config.path}: [algo] name = \"hpc_aux\" composes an hpc_drake task's primitives; "
                          f"[env] id {config.env.id!r} is not one of {sorted(ENV_IDS)}")
    if mode != "flat":
        raise ConfigError(f"{config.path}: [algo] name = \"hpc_aux\" sends the composed action itself: set [env] "
                          f"kwargs mode = \"flat\", got {mode!r}")
    try:
        check_composed_task(task, config.algo)
    except ValueError as error:
        raise ConfigError(f"{config.path}: [algo] hpc_aux on {config.env.id}: {error}") from None
    for child in get_task(task).children:
        directory = config.algo.checkpoint_dir(child)
        if directory == SCRIPTED:  # hpc_drake.systems.scripted's, no checkpoint
            continue
        for name in (METADATA_FILE, WEIGHTS_FILE):
            if not (Path(directory) / name).is_file():
                raise ConfigError(f"{config.path}: [algo] primitives: no checkpoint for {child!r}: "
                                  f"{Path(directory) / name} does not exist")


def _build(cls, table, section: str, source: str):
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [{section}] must be a table")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{source}: unknown field(s) {unknown} in [{section}]; known fields: {sorted(fields)}"
        )
    for name, f in fields.items():
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and name not in table:
            raise ConfigError(f"{source}: [{section}] is missing the required field {name!r}")
    values = {}
    for key, value in table.items():
        if not _matches(value, hints[key]):
            raise ConfigError(
                f"{source}: [{section}] field {key!r} must be {_describe(hints[key])}, "
                f"got {type(value).__name__} {value!r}"
            )
        values[key] = float(value) if _is_float(hints[key]) and isinstance(value, int) else value
    try:
        return cls(**values)
    except ValueError as e:
        raise ConfigError(f"{source}: [{section}] {e}") from None


def _is_float(hint) -> bool:
    return hint is float or (typing.get_origin(hint) in (typing.Union, types.UnionType) and float in typing.get_args(hint))


def _matches(value, hint) -> bool:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:  # TOML writes 1 for 1.0; accept ints
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if hint is dict or origin is dict:
        return isinstance(value, dict)
    if origin is list:
        (item,) = typing.get_args(hint)
        return isinstance(value, list) and all(_matches(v, item) for v in value)
    raise TypeError(f"config type {hint!r} is not supported")  # a bug in a dataclass here


def _describe(hint) -> str:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(h) for h in typing.get_args(hint) if h is not type(None))
    if origin is list:
        return f"a list of {_describe(typing.get_args(hint)[0])}"
    if hint is dict or origin is dict:
        return "a table"
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}.get(hint, str(hint))
