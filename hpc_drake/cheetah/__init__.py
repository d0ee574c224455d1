"""Gymnasium's half-cheetah (half_cheetah.xml, MuJoCo) in Drake, and its walk / run / jog envs.

The lighter model issue 15 allows for the paper's failure case while the humanoid
(hpc_drake.humanoid) cannot be trained here in one working window; the humanoid stays the goal.
It reuses the humanoid's loader (humanoid.mjcf, humanoid.model.finish_mjcf_plant), primitive
sources (humanoid.primitives), jog controller (humanoid.controller.build_composed_controller)
and env base class (humanoid.env_base.LocomotionEnv).

    model.py         the Drake plant (add_half_cheetah): the parser plus the load-time fixes
    tasks.py         targets, reward, time limit: the one home of the task constants
    env.py           CheetahEnv: hpc_drake/CheetahWalk-v0, CheetahRun-v0, CheetahJog-v0
    registration.py  the env ids

See docs/humanoid.md, "The lighter model: the half-cheetah".
"""
