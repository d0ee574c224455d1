"""hpc_drake: Hierarchical Primitive Composition (Lee & Choi, RA-L 2022) on Drake."""

__version__ = "0.1.0"

from hpc_drake.envs import register_envs as _register_envs  # noqa: E402

_register_envs()
