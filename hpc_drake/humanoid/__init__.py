"""The humanoid of Gymnasium's humanoid.xml (MuJoCo) in Drake, and its walk / run / jog envs.

    mjcf.py          what the file says (read at run time from the installed gymnasium)
    model.py         the Drake plant: Drake's MJCF parser plus what it leaves out (add_humanoid)
    tasks.py         targets, reward, termination: the one home of the task constants
    observation.py   Humanoid-v5's observation (348-D, its flags; MuJoCo's conventions)
    primitives.py    the walking and running primitives' sources (checkpoints, placeholders)
    controller.py    the jog controller: the arm's PrimitiveSystem, GaussianComposer, ActionSquash
    env_base.py      LocomotionEnv: the kwargs, Diagram, reset and step both envs share
    camera.py        render_mode='rgb_array': the camera that follows the model, the floor's marks
    env.py           HumanoidEnv: hpc_drake/HumanoidWalk-v0, HumanoidRun-v0, HumanoidJog-v0
    registration.py  the env ids

mjcf.py, model.py (finish_mjcf_plant), primitives.py, controller.py (build_composed_controller),
env_base.py (LocomotionEnv) and camera.py also serve the lighter models (hpc_drake.cheetah,
hpc_drake.walker).

Nothing here is imported by `import hpc_drake` but the registration (no Drake import).
See docs/humanoid.md.
"""
