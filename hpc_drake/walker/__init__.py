"""Gymnasium's walker2d (walker2d_v5.xml, MuJoCo) in Drake, and its walk / run / jog envs.

The second lighter model issue 15 allows for the paper's failure case while the humanoid
(hpc_drake.humanoid) cannot be trained here in one working window; the humanoid stays the goal.
The half-cheetah (hpc_drake.cheetah) cannot fall, so a blend of its gaits costs it only speed;
the walker can, as the humanoid can. It reuses the humanoid's loader (humanoid.mjcf,
humanoid.model.finish_mjcf_plant), primitive sources (humanoid.primitives), jog controller
(humanoid.controller.build_composed_controller) and env base class (humanoid.env_base).

    model.py         the Drake plant (add_walker2d): the parser plus the load-time fixes
    tasks.py         targets, reward, healthy range, time limit: the one home of the task constants
    env.py           WalkerEnv: hpc_drake/WalkerWalk-v0, WalkerRun-v0, WalkerJog-v0
    registration.py  the env ids

See docs/humanoid.md, "The second lighter model: the walker".
"""
