"""Experiments: sweeps of variants x seeds on Ray Tune, and the plots and summaries of them.

    hpc-drake sweep SWEEP.toml [--out DIR] [--address ADDR] [--max-concurrent N]
    hpc-drake plot SWEEP_DIR [--out DIR] [--copy-trials]
"""
