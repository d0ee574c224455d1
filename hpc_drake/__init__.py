"""hpc_drake: Hierarchical Primitive Composition (Lee & Choi, RA-L 2022) on Drake."""

__version__ = "0.1.0"
