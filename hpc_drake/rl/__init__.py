"""Reinforcement learning for hpc_drake, with no RL library at run time.

networks.py   GaussianActor, WeightActor (shared with the Drake systems)
sac.py        SAC for primitives;  meta_sac.py  meta-SAC for compound policies
replay.py     replay buffer (n-step);  critics.py  twin Q critics
trainer.py    the training loop;  config.py  TOML configs;  logger.py  CSV / TensorBoard / tqdm
train.py, evaluate.py   the `hpc-drake train` / `hpc-drake evaluate` subcommands
envutil.py    env helpers;  publish.py  ship a run under training/ (policies: hpc_drake.checkpoints)
"""
