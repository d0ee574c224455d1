"""Save and load primitives (GaussianActor), meta-policies (WeightActor) and ComposeNet actors.

One directory per policy:
    DIR/policy.pt    torch state_dict (weights and the observation normaliser's buffers)
    DIR/policy.json  format_version, kind, task, feature_names, action_names, obs_dim, out_dim,
                     hidden_sizes, training_steps, seed, evaluation, package_version, created, extra
                     [, architecture: what a network that is more than (obs_dim, out_dim, hidden_sizes)
                     needs to be built again; a composenet's trunks and composition size]
                     [, auxiliary: a meta-policy's trainable auxiliary primitive (rl/composed_sac.py):
                     its file, feature_names, action_names, obs_dim, out_dim, hidden_sizes]
    DIR/policy.auxiliary.pt   that auxiliary's state_dict (a GaussianActor over the compound
                     task's features and actions); only with an auxiliary
A meta-policy with an auxiliary weighs its primitives and then the auxiliary: its action_names
end with "auxiliary". Its policy.json has format_version 2 (a package that reads only 1 then
says so, instead of running P + 1 weights over P primitives); every other checkpoint is
written with format_version 1 as before, and both are read.
Writes are atomic: the files are written into a temporary directory next to DIR, which is then
renamed to DIR (an existing DIR is moved aside first and removed only once the new one is in
place). For a meta_policy, action_names are the names of the primitives it weighs.
Shipped checkpoints live in training/checkpoints/<task>/ (default_checkpoint_dir).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import pathlib
import shutil
import tempfile
from typing import Any

import torch

from hpc_drake import __version__
from hpc_drake.baselines.composenet import ComposeNetActor
from hpc_drake.rl.networks import GaussianActor, WeightActor
from hpc_drake.tasks.spec import FEATURE_SIZES

FORMAT_VERSION = 1  # what every checkpoint without an auxiliary is written with
AUXILIARY_FORMAT_VERSION = 2  # a meta-policy with an auxiliary primitive
READ_FORMAT_VERSIONS = (FORMAT_VERSION, AUXILIARY_FORMAT_VERSION)
AUXILIARY_NAME = "auxiliary"  # the last action name of a meta-policy with an auxiliary
AUXILIARY_FILE = "policy.auxiliary.pt"
KINDS = {"primitive": GaussianActor, "meta_policy": WeightActor, "composenet": ComposeNetActor}
# the kinds whose module gives (mean, log_std) of a tanh-squashed Gaussian over the task's actions
# ("composed": rl/composed_sac.py's actor, which is exported as a meta_policy, not in KINDS)
GAUSSIAN_KINDS = ("primitive", "composenet", "composed")
WEIGHTS_FILE, METADATA_FILE = "policy.pt", "policy.json"
DEFAULT_CHECKPOINT_ROOT = pathlib.Path(__file__).resolve().parent.parent / "training" / "checkpoints"
_REQUIRED = {
    "format_version": int, "kind": str, "task": str, "feature_names": list, "action_names": list,
    "obs_dim": int, "out_dim": int, "hidden_sizes": list, "training_steps": int, "seed": int,
    "package_version": str, "created": str,
}


class CheckpointError(ValueError):
    """A checkpoint is missing, corrupt, of an unknown format, or not the one expected."""


def default_checkpoint_dir(task: str) -> pathlib.Path:
    """Where the shipped checkpoint of `task` (its primitive or its meta-policy) lives."""
    return DEFAULT_CHECKPOINT_ROOT / task


def _obs_dim(feature_names) -> int:
    """The observation size the names add up to: an Appendix B feature counts its size; any
    other name (a non-project env's per-entry names, obs_0, obs_1, ...) counts one entry."""
    return sum(FEATURE_SIZES.get(f, 1) for f in feature_names)


def _out_dim(module) -> int:
    return module.num_primitives if isinstance(module, WeightActor) else module.act_dim


def save_policy(directory, module, *, kind, task, feature_names, action_names, hidden_sizes,
                training_steps, seed, evaluation=None, extra=None, auxiliary=None,
                auxiliary_action_names=None) -> pathlib.Path:
    """Write `module` and its metadata to `directory` atomically; returns the directory.
    auxiliary: a meta-policy's auxiliary primitive (a GaussianActor over `feature_names`, with
    `auxiliary_action_names`, the compound task's actions); then action_names end with
    "auxiliary" (module doc)."""
    directory = pathlib.Path(directory)
    if kind not in KINDS:
        raise CheckpointError(f"kind must be one of {list(KINDS)}, got {kind!r}")
    if not isinstance(module, KINDS[kind]):
        raise CheckpointError(f"a {kind} checkpoint holds a {KINDS[kind].__name__}, got {type(module).__name__}")
    feature_names, action_names = list(feature_names), list(action_names)
    hidden_sizes = [int(h) for h in hidden_sizes]
    obs_dim = _obs_dim(feature_names)
    if module.obs_dim != obs_dim:
        raise CheckpointError(f"module.obs_dim is {module.obs_dim} but feature_names {feature_names} add up to {obs_dim}")
    if _out_dim(module) != len(action_names):
        raise CheckpointError(f"module's output has {_out_dim(module)} dims but {len(action_names)} action_names given")
    if tuple(hidden_sizes) != tuple(module.hidden):
        raise CheckpointError(f"hidden_sizes {hidden_sizes} differ from the module's {list(module.hidden)}")
    if evaluation is not None and not isinstance(evaluation, dict):
        raise CheckpointError(f"evaluation must be a dict or None, got {type(evaluation).__name__}")
    aux_metadata = None
    if auxiliary is not None:
        aux_metadata = _auxiliary_metadata(auxiliary, kind, feature_names, action_names, auxiliary_action_names)
    metadata = {
        "format_version": FORMAT_VERSION if auxiliary is None else AUXILIARY_FORMAT_VERSION,
        "kind": kind,
        "task": str(task),
        "feature_names": feature_names,
        "action_names": action_names,
        "obs_dim": obs_dim,
        "out_dim": len(action_names),
        "hidden_sizes": hidden_sizes,
        "training_steps": int(training_steps),
        "seed": int(seed),
        "evaluation": evaluation,
        "package_version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "extra": extra,
    }
    if hasattr(module, "architecture"):
        metadata["architecture"] = module.architecture()
    if aux_metadata is not None:
        metadata["auxiliary"] = aux_metadata
    try:
        text = json.dumps(metadata, indent=2, sort_keys=False, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise CheckpointError(f"evaluation/extra must be plain JSON (no NaN): {error}") from None
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{directory.name}.tmp-", dir=directory.parent))
    try:
        os.chmod(tmp, 0o755)  # mkdtemp makes it private; checkpoints are shared artefacts
        state = {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}
        torch.save(state, tmp / WEIGHTS_FILE)
        if auxiliary is not None:
            torch.save({k: v.detach().cpu().clone() for k, v in auxiliary.state_dict().items()}, tmp / AUXILIARY_FILE)
        (tmp / METADATA_FILE).write_text(text + "\n")
        _fsync_dir_files(tmp)
        _replace_dir(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory


def _auxiliary_metadata(auxiliary, kind, feature_names, action_names, auxiliary_action_names) -> dict:
    if kind != "meta_policy":
        raise CheckpointError(f"only a meta_policy checkpoint carries an auxiliary primitive, not a {kind}")
    if not isinstance(auxiliary, GaussianActor):
        raise CheckpointError(f"the auxiliary is a GaussianActor, got {type(auxiliary).__name__}")
    if not action_names or action_names[-1] != AUXILIARY_NAME or action_names.count(AUXILIARY_NAME) != 1:
        raise CheckpointError(f"with an auxiliary, the meta-policy's action_names end with {AUXILIARY_NAME!r} "
                              f"(once), got {action_names}")
    names = list(auxiliary_action_names or [])
    if len(names) != auxiliary.act_dim:
        raise CheckpointError(f"the auxiliary has {auxiliary.act_dim} action dims but auxiliary_action_names "
                              f"{names} are {len(names)}")
    if auxiliary.obs_dim != _obs_dim(feature_names):
        raise CheckpointError(f"the auxiliary's obs_dim is {auxiliary.obs_dim} but feature_names add up to "
                              f"{_obs_dim(feature_names)}")
    return {"file": AUXILIARY_FILE, "feature_names": list(feature_names), "action_names": names,
            "obs_dim": auxiliary.obs_dim, "out_dim": auxiliary.act_dim, "hidden_sizes": list(auxiliary.hidden)}


def _fsync_dir_files(path: pathlib.Path) -> None:
    for f in path.iterdir():
        with open(f, "rb") as handle:
            os.fsync(handle.fileno())


def _replace_dir(new: pathlib.Path, target: pathlib.Path) -> None:
    """Rename `new` to `target`; an existing target is moved aside first, restored on failure."""
    if not target.exists():
        os.rename(new, target)
        return
    old = pathlib.Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
    os.rmdir(old)
    os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _read_metadata(directory: pathlib.Path) -> dict:
    path = directory / METADATA_FILE
    if not directory.is_dir():
        raise CheckpointError(f"checkpoint directory {directory} does not exist")
    if not path.is_file():
        raise CheckpointError(f"checkpoint file {path} does not exist")
    try:
        metadata = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise CheckpointError(f"{path}: corrupt JSON ({error})") from None
    if not isinstance(metadata, dict):
        raise CheckpointError(f"{path}: expected a JSON object, got {type(metadata).__name__}")
    if metadata.get("format_version") not in READ_FORMAT_VERSIONS:
        raise CheckpointError(
            f"{path}: field 'format_version' is {metadata.get('format_version')!r}; this package reads "
            f"{' and '.join(map(str, READ_FORMAT_VERSIONS))}"
        )
    has_auxiliary = "auxiliary" in metadata
    if has_auxiliary != (metadata["format_version"] == AUXILIARY_FORMAT_VERSION):
        raise CheckpointError(f"{path}: format_version {metadata['format_version']} "
                              f"{'without' if not has_auxiliary else 'with'} an 'auxiliary' field (version "
                              f"{AUXILIARY_FORMAT_VERSION} is a meta-policy with an auxiliary, and only it)")
    for field, kind in _REQUIRED.items():
        if field not in metadata:
            raise CheckpointError(f"{path}: field {field!r} is missing")
        if not isinstance(metadata[field], kind) or isinstance(metadata[field], bool):
            raise CheckpointError(f"{path}: field {field!r} should be a {kind.__name__}, got {metadata[field]!r}")
    if metadata["kind"] not in KINDS:
        raise CheckpointError(f"{path}: field 'kind' is {metadata['kind']!r}, expected one of {list(KINDS)}")
    for field in ("feature_names", "action_names"):
        if not all(isinstance(name, str) for name in metadata[field]):
            raise CheckpointError(f"{path}: field {field!r} must be a list of names (strings), got {metadata[field]!r}")
    hidden = metadata["hidden_sizes"]
    if not all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in hidden):
        raise CheckpointError(f"{path}: field 'hidden_sizes' must be a list of layer widths (whole numbers "
                              f"> 0), got {hidden!r}")
    for field in ("obs_dim", "out_dim"):
        if metadata[field] < 1:
            raise CheckpointError(f"{path}: field {field!r} must be >= 1, got {metadata[field]!r}")
    try:
        obs_dim = _obs_dim(metadata["feature_names"])
    except CheckpointError as error:
        raise CheckpointError(f"{path}: field 'feature_names': {error}") from None
    if obs_dim != metadata["obs_dim"]:
        raise CheckpointError(f"{path}: field 'obs_dim' is {metadata['obs_dim']} but feature_names add up to {obs_dim}")
    if len(metadata["action_names"]) != metadata["out_dim"]:
        raise CheckpointError(f"{path}: field 'out_dim' is {metadata['out_dim']} but there are "
                              f"{len(metadata['action_names'])} action_names")
    return metadata


def load_policy(directory, *, kind=None, task=None, feature_names=None, action_names=None):
    """-> (module in eval mode, metadata dict). CheckpointError names the file and field."""
    directory = pathlib.Path(directory)
    metadata = _read_metadata(directory)
    json_path = directory / METADATA_FILE
    for field, expected in (("kind", kind), ("task", task), ("feature_names", feature_names),
                            ("action_names", action_names)):
        if expected is None:
            continue
        expected = list(expected) if field.endswith("names") else expected
        if metadata[field] != expected:
            raise CheckpointError(f"{json_path}: field {field!r} is {metadata[field]!r}, expected {expected!r}")
    module = _build_module(metadata, json_path)
    weights_path = directory / WEIGHTS_FILE
    if not weights_path.is_file():
        raise CheckpointError(f"checkpoint file {weights_path} does not exist")
    try:
        state = torch.load(weights_path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for a corrupt file
        raise CheckpointError(f"{weights_path}: corrupt weights ({type(error).__name__}: {error})") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{weights_path}: expected a state_dict, got {type(state).__name__}")
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as error:
        first = str(error).strip().splitlines()
        raise CheckpointError(
            f"{weights_path}: weights do not fit the network described by {json_path} "
            f"(obs_dim, out_dim, hidden_sizes): {' '.join(first[:3])}"
        ) from None
    module.eval()
    return module, metadata


def load_auxiliary(directory, metadata: dict | None = None):
    """The auxiliary primitive of the meta-policy checkpointed in `directory` (a GaussianActor
    in eval mode), or None when it has none. `metadata`: its policy.json, already read."""
    directory = pathlib.Path(directory)
    metadata = _read_metadata(directory) if metadata is None else metadata
    aux = metadata.get("auxiliary")
    if aux is None:
        return None
    json_path = directory / METADATA_FILE
    if not isinstance(aux, dict):
        raise CheckpointError(f"{json_path}: field 'auxiliary' must be an object, got {aux!r}")
    for field, kind in (("file", str), ("feature_names", list), ("action_names", list), ("obs_dim", int),
                        ("out_dim", int), ("hidden_sizes", list)):
        if not isinstance(aux.get(field), kind) or isinstance(aux.get(field), bool):
            raise CheckpointError(f"{json_path}: field 'auxiliary.{field}' should be a {kind.__name__}, "
                                  f"got {aux.get(field)!r}")
    if metadata["kind"] != "meta_policy" or metadata["action_names"][-1:] != [AUXILIARY_NAME]:
        raise CheckpointError(f"{json_path}: an auxiliary belongs to a meta_policy whose action_names end with "
                              f"{AUXILIARY_NAME!r}")
    if aux["feature_names"] != metadata["feature_names"] or aux["obs_dim"] != _obs_dim(aux["feature_names"]):
        raise CheckpointError(f"{json_path}: field 'auxiliary.feature_names' must be the meta-policy's "
                              f"{metadata['feature_names']}, adding up to obs_dim")
    if len(aux["action_names"]) != aux["out_dim"]:
        raise CheckpointError(f"{json_path}: field 'auxiliary.out_dim' is {aux['out_dim']} but there are "
                              f"{len(aux['action_names'])} auxiliary action_names")
    path = directory / aux["file"]
    if pathlib.Path(aux["file"]).name != aux["file"] or not path.is_file():
        raise CheckpointError(f"checkpoint file {path} (the auxiliary's) does not exist")
    module = GaussianActor(aux["obs_dim"], aux["out_dim"], tuple(aux["hidden_sizes"]))
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
        module.load_state_dict(state, strict=True)
    except Exception as error:
        first = str(error).strip().splitlines()[:3]
        raise CheckpointError(f"{path}: the auxiliary's weights do not load or do not fit field 'auxiliary' of "
                              f"{json_path}: {' '.join(first)}") from None
    module.eval()
    return module


def _build_module(metadata: dict, json_path: pathlib.Path):
    """The untrained network the metadata describes (a class with `from_metadata` reads more
    than the sizes from it, e.g. a composenet its `architecture`)."""
    cls = KINDS[metadata["kind"]]
    if not hasattr(cls, "from_metadata"):
        return cls(metadata["obs_dim"], metadata["out_dim"], tuple(metadata["hidden_sizes"]))
    try:
        return cls.from_metadata(metadata)
    except (KeyError, TypeError, ValueError) as error:
        detail = f"field {error.args[0]!r} is missing" if isinstance(error, KeyError) else str(error)
        raise CheckpointError(f"{json_path}: cannot build its {metadata['kind']} network: {detail}") from None


def update_evaluation(directory, evaluation: dict) -> None:
    """Rewrite the JSON's `evaluation` field atomically (temp file in DIR, then os.replace)."""
    directory = pathlib.Path(directory)
    if not isinstance(evaluation, dict):
        raise CheckpointError(f"evaluation must be a dict, got {type(evaluation).__name__}")
    metadata = _read_metadata(directory)
    metadata["evaluation"] = evaluation
    try:
        text = json.dumps(metadata, indent=2, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise CheckpointError(f"evaluation must be plain JSON (no NaN): {error}") from None
    fd, tmp = tempfile.mkstemp(prefix=f".{METADATA_FILE}.tmp-", dir=directory)
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, (directory / METADATA_FILE).stat().st_mode & 0o777)  # mkstemp makes it 0600
        os.replace(tmp, directory / METADATA_FILE)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def describe(metadata: dict[str, Any]) -> str:
    """One line for logs: kind, task, steps, evaluation."""
    return (f"{metadata['kind']} for {metadata['task']} ({metadata['training_steps']} steps, seed "
            f"{metadata['seed']}, evaluation {metadata.get('evaluation')})")
