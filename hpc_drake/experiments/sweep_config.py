"""Sweep files: a base train config, variants that override it, seeds and an env-step budget.

    [sweep]
    base = "../configs/picking.toml"   # a train config, relative to this file
    seeds = [0, 1, 2]
    total_steps = 60000                # every trial's budget in 50 ms steps (equal within a sweep)
    eval_every = 5000                  # optional: every trial evaluates this often (50 ms steps)

    [variants.hpc]                     # no overrides: the base config as it is

    [variants.binary]
    env.kwargs.composition = "binary"  # dotted keys or tables: [env], [algo], [train] overrides

    [variants.flat]
    base = "../configs/picking_flat.toml"   # a variant may start from another train config

Overrides merge into the base config's tables key by key (a table inside a table, such as
env.kwargs, merges too), and the result is checked as any train config is: an unknown field
stops with its name. The sweep owns each trial's seed, budget and run directory, so a
variant may not set [train] seed, total_steps or out_dir.

Budgets count 50 ms policy steps, so that a variant whose env holds each action for
`decision_interval` = k policy steps (env.kwargs; Fig. 5's "binary, held 30 steps") gets the
same time on the robot as the others: its trials run total_steps / k env steps, evaluate every
eval_every / k (rounded), and `hpc-drake plot` draws them against 50 ms steps too.
"""

from __future__ import annotations

import copy
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from hpc_drake.rl.config import ConfigError, ExperimentConfig, check_config, config_from_dict

SWEEP_FIELDS = {"base", "seeds", "total_steps", "eval_every"}
VARIANT_FIELDS = {"base", "env", "algo", "train"}
SWEEP_OWNED = {"seed", "total_steps", "out_dir"}  # [train] fields the sweep sets per trial
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class Trial:
    variant: str
    seed: int

    @property
    def key(self) -> str:
        """The trial's directory under the sweep's out dir."""
        return f"{self.variant}/seed_{self.seed}"


@dataclass
class Sweep:
    name: str  # the sweep file's stem
    path: Path
    seeds: list[int]
    total_steps: int  # 50 ms policy steps
    variants: dict[str, dict]  # name -> {"base": Path, "overrides": {table: {...}}}
    eval_every: int | None = None  # 50 ms policy steps; None: each variant's own [train] eval_every

    def trials(self) -> list[Trial]:
        return [Trial(v, s) for v in self.variants for s in self.seeds]

    def trial_config(self, trial: Trial, out_dir) -> ExperimentConfig:
        """The train config of one trial: its variant's base + overrides, its seed, budget and dir."""
        variant = self.variants[trial.variant]
        base = variant["base"]
        data = merge(_read_toml(base), variant["overrides"])
        data.setdefault("train", {})
        k = policy_steps_per_env_step(data)
        data["train"].update(seed=trial.seed, total_steps=env_steps(self.total_steps, k),
                             out_dir=str(Path(out_dir) / trial.key), progress=False)
        if self.eval_every is not None:
            data["train"]["eval_every"] = env_steps(self.eval_every, k)
        return config_from_dict(data, source=f"{self.path} [variants.{trial.variant}] over {base}",
                                name=f"{self.name}/{trial.key}")


def policy_steps_per_env_step(config_data: dict) -> int:
    """The 50 ms policy steps one env step takes: the env's decision_interval (default 1)."""
    k = config_data.get("env", {}).get("kwargs", {}).get("decision_interval", 1)
    return k if isinstance(k, int) and not isinstance(k, bool) and k >= 1 else 1  # the env rejects the rest


def env_steps(policy_steps: int, k: int) -> int:
    """A budget of 50 ms policy steps in env steps of k policy steps each (at least one)."""
    return max(1, round(policy_steps / k))


def merge(base: dict, overrides: dict) -> dict:
    """base with overrides merged in, table by table (a copy; neither input changes)."""
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _read_toml(path: Path) -> dict:
    if not path.is_file():
        raise ConfigError(f"file {str(path)!r} does not exist")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None


def load_sweep(path) -> Sweep:
    """Read and check a sweep file, and every trial's train config, before anything runs."""
    path = Path(path)
    data = _read_toml(path)
    unknown = sorted(set(data) - {"sweep", "variants"})
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {unknown}; expected [sweep] and [variants.NAME]")
    if "sweep" not in data:
        raise ConfigError(f"{path}: missing table [sweep]")
    head = data["sweep"]
    unknown = sorted(set(head) - SWEEP_FIELDS)
    if unknown:
        raise ConfigError(f"{path}: unknown field(s) {unknown} in [sweep]; known fields: {sorted(SWEEP_FIELDS)}")
    for name in ("seeds", "total_steps"):
        if name not in head:
            raise ConfigError(f"{path}: [sweep] is missing the required field {name!r}")
    seeds = head["seeds"]
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
        raise ConfigError(f"{path}: [sweep] field 'seeds' must be a non-empty list of integers >= 0, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"{path}: [sweep] field 'seeds' lists a seed twice: {seeds!r}")
    steps = head["total_steps"]
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
        raise ConfigError(f"{path}: [sweep] field 'total_steps' must be an integer >= 1, got {steps!r}")
    every = head.get("eval_every")
    if every is not None and (not isinstance(every, int) or isinstance(every, bool) or every < 1):
        raise ConfigError(f"{path}: [sweep] field 'eval_every' must be an integer >= 1, got {every!r}")
    if "base" in head and not isinstance(head["base"], str):
        raise ConfigError(f"{path}: [sweep] field 'base' must be a string (a train config path), got {head['base']!r}")

    raw = data.get("variants")
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f"{path}: no variants; add at least one [variants.NAME] table")
    variants = {}
    for name, table in raw.items():
        where = f"{path}: [variants.{name}]"
        if not NAME.match(name):
            raise ConfigError(f"{where}: a variant name is a directory name: letters, digits, '_', '-', '.'")
        if not isinstance(table, dict):
            raise ConfigError(f"{where} must be a table")
        unknown = sorted(set(table) - VARIANT_FIELDS)
        if unknown:
            raise ConfigError(f"{where}: unknown field(s) {unknown}; known fields: {sorted(VARIANT_FIELDS)}")
        base = table.get("base", head.get("base"))
        if base is None:
            raise ConfigError(f"{where}: no base train config ([sweep] base or the variant's own base)")
        if not isinstance(base, str):
            raise ConfigError(f"{where}: field 'base' must be a string (a train config path), got {base!r}")
        owned = sorted(SWEEP_OWNED & set(table.get("train", {})))
        if owned:
            raise ConfigError(f"{where}: [train] {owned} are set by the sweep for every trial (seeds, total_steps, "
                              "the run directory); remove them from the variant")
        variants[name] = {"base": (path.parent / base).resolve(),
                          "overrides": {k: v for k, v in table.items() if k != "base"}}
    if every is not None:
        clash = [name for name, v in variants.items() if "eval_every" in v["overrides"].get("train", {})]
        if clash:
            raise ConfigError(f"{path}: [sweep] eval_every is set, so [variants.{clash[0]}] may not set "
                              "[train] eval_every")
    sweep = Sweep(name=path.stem, path=path, seeds=list(seeds), total_steps=steps, variants=variants,
                  eval_every=every)
    for variant in variants:  # every trial's config is checked now, as train checks it, not when its turn comes
        check_config(sweep.trial_config(Trial(variant, seeds[0]), Path("runs")))
    return sweep
