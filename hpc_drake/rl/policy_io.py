"""Export / load trained actors: hpc_drake.checkpoints for the project's tasks, and a
generic twin of that format for other envs (Gymnasium's Pendulum-v1, test envs).

hpc_drake.checkpoints only accepts the project's feature names (it derives obs_dim from
them, which is what lets the Drake systems check their inputs). Policies of other envs
have generic names (obs_0, ...), so they are written in the same layout (policy.pt state
dict + policy.json with the same fields) plus "obs_dim_source": "generic"; only
`hpc-drake evaluate` (load_any_policy) reads those, the Drake systems never do.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path

import torch

from hpc_drake import __version__
from hpc_drake.rl.networks import GaussianActor, WeightActor
from hpc_drake.tasks.spec import FEATURE_SIZES

KINDS = {"primitive": GaussianActor, "meta_policy": WeightActor}
GENERIC = "generic"


def export_policy(directory, module, *, kind, task, feature_names, action_names, hidden_sizes,
                  training_steps, seed, evaluation=None, extra=None) -> Path:
    from hpc_drake import checkpoints

    kwargs = dict(kind=kind, task=task, feature_names=list(feature_names), action_names=list(action_names),
                  hidden_sizes=list(hidden_sizes), training_steps=training_steps, seed=seed,
                  evaluation=evaluation, extra=extra)
    if all(name in FEATURE_SIZES for name in feature_names):
        return checkpoints.save_policy(directory, module, **kwargs)
    return _save_generic(Path(directory), module, **kwargs)


def _save_generic(directory: Path, module, **meta) -> Path:
    metadata = {
        "format_version": 1,
        **{k: meta[k] for k in ("kind", "task", "feature_names", "action_names")},
        "obs_dim": module.obs_dim,
        "out_dim": len(meta["action_names"]),
        "hidden_sizes": meta["hidden_sizes"],
        "training_steps": int(meta["training_steps"]),
        "seed": int(meta["seed"]),
        "evaluation": meta["evaluation"],
        "package_version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "extra": meta["extra"],
        "obs_dim_source": GENERIC,
    }
    directory.mkdir(parents=True, exist_ok=True)
    # each file atomically (temp + rename); weights first, so a JSON always has its weights
    tmp = directory / "policy.pt.tmp"
    torch.save({k: v.detach().cpu().clone() for k, v in module.state_dict().items()}, tmp)
    os.replace(tmp, directory / "policy.pt")
    tmp = directory / "policy.json.tmp"
    tmp.write_text(json.dumps(metadata, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, directory / "policy.json")
    return directory


def load_any_policy(directory):
    """-> (module, metadata) for a project checkpoint or a generic one."""
    from hpc_drake import checkpoints

    directory = Path(directory)
    json_path = directory / "policy.json"
    try:
        metadata = json.loads(json_path.read_text())
    except (OSError, ValueError):
        metadata = None
    if not (isinstance(metadata, dict) and metadata.get("obs_dim_source") == GENERIC):
        return checkpoints.load_policy(directory)  # its errors name the file and field
    if metadata.get("kind") not in KINDS:
        raise checkpoints.CheckpointError(f"{json_path}: field 'kind' is {metadata.get('kind')!r}")
    try:
        module = KINDS[metadata["kind"]](metadata["obs_dim"], metadata["out_dim"], tuple(metadata["hidden_sizes"]))
        module.load_state_dict(torch.load(directory / "policy.pt", map_location="cpu", weights_only=True))
    except (OSError, KeyError, RuntimeError) as e:
        raise checkpoints.CheckpointError(f"{directory}: cannot load the generic policy: {e}") from None
    return module.eval(), metadata
