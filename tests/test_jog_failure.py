"""The failure-case measurement (hpc_drake.experiments.jog_failure): its statistics by hand, the
fixed-weights sweep over stand-in primitives, the figures and summary it writes, bad input."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

import hpc_drake  # noqa: F401  (registers the envs)
from hpc_drake.experiments import jog_failure

JOG = "hpc_drake/CheetahJog-v0"
ROOT = Path(__file__).resolve().parents[1]


def test_overlap_coefficient_by_hand():
    edges = np.linspace(0.0, 4.0, 5)  # bins [0,1) [1,2) [2,3) [3,4]
    a = np.array([0.5, 1.5, 1.5, 2.5])
    assert jog_failure.overlap_coefficient(a, a, edges) == pytest.approx(1.0)
    assert jog_failure.overlap_coefficient(a, np.array([3.5, 3.6]), edges) == pytest.approx(0.0)
    # a: 1/4, 2/4, 1/4, 0; b: 0, 1/2, 0, 1/2 -> min sums to 1/2
    assert jog_failure.overlap_coefficient(a, np.array([1.2, 3.2]), edges) == pytest.approx(0.5)


def test_precision_shares_by_hand():
    # one step, two primitives, two dims: w = (0.5, 0.5), stds (1, 2) on dim 0 and (1, 1) on dim 1
    shares = jog_failure.precision_shares(np.array([[0.5, 0.5]]), np.array([[[1.0, 1.0], [2.0, 1.0]]]))
    np.testing.assert_allclose(shares[0], [[0.8, 0.5], [0.2, 0.5]])  # 0.5 / (0.5 + 0.125) = 0.8


def test_weights_parse_sorted_with_both_primitives_alone():
    assert jog_failure.parse_weights("1,0.5,0,0.5") == (0.0, 0.5, 1.0)


def test_fixed_weights_put_one_minus_w_on_walking_and_w_on_running():
    np.testing.assert_allclose(jog_failure.fixed_weight_policy(0.3, 2)(None), [0.7, 0.3], rtol=1e-6)


def test_the_sweep_over_stand_in_primitives_writes_its_figures_and_summary(tmp_path):
    result, runs, samples = jog_failure.measure([], [], JOG, episodes=1, seed=7, weights=(0.0, 0.5, 1.0),
                                                env_kwargs={"primitives": "placeholder", "max_episode_steps": 6},
                                                log=lambda line: None)
    assert [row["w_run"] for row in result["speed_vs_weight"]] == [0.0, 0.5, 1.0]
    assert result["targets"] == {"walk": 1.0, "jog": 2.5, "run": 4.0}
    assert result["policy_period"] == pytest.approx(0.05)
    for row in result["speed_vs_weight"]:
        assert row["mean_length"] == 6
        np.testing.assert_allclose(row["mean_weights"], [1 - row["w_run"], row["w_run"]], atol=1e-6)
        np.testing.assert_allclose(row["mean_primitive_std"], [0.5, 0.5])  # the placeholders' constant std
        np.testing.assert_allclose(row["mean_precision_share"], [1 - row["w_run"], row["w_run"]], atol=1e-9)
    assert samples["walk"].shape == (6, 6)  # six steps x the six actuated hinges
    assert result["joints"] == ["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"]
    jog_failure.plot_speed_vs_weight(result, tmp_path / "speed.png")
    jog_failure.plot_jog_episode({"walk": runs["walk"]}, result["targets"], 0.05, tmp_path / "episode.png")
    overlaps = {"walk": {j: 0.5 for j in result["joints"]}}
    jog_failure.plot_joint_velocities({"walk": samples["walk"], "flat SAC jog": samples["run"]}, result["joints"],
                                      overlaps, tmp_path / "joints.png")
    jog_failure.write_summary(result, tmp_path / "summary.md", "the command")
    jog_failure.render_gaits(JOG, {}, 7, tmp_path / "gaits.png", every=0.1,
                             env_kwargs={"primitives": "placeholder", "max_episode_steps": 6})
    height, width = plt.imread(tmp_path / "gaits.png").shape[:2]
    # two rows (walk, run) of four square frames (the reset and steps 2, 4, 6 of 50 ms) and a label each
    assert height / width == pytest.approx(2 * (2 + 0.45) / (4 * 2), rel=0.15)
    for name in ("speed.png", "episode.png", "joints.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    summary = (tmp_path / "summary.md").read_text()
    assert "| 0.5 |" in summary and "the command" in summary and "| 0/1 |" in summary  # no fall in 6 steps


def test_a_walker_blend_that_falls_is_counted_and_shown(tmp_path):
    """The walker can fall: the placeholder primitives' zero-mean blend (zero torque) collapses
    it, which the healthy termination ends before the 300-step limit (67 steps from seed 7)."""
    result, _, _ = jog_failure.measure([], [], "hpc_drake/WalkerJog-v0", episodes=1, seed=7, weights=(0.0, 1.0),
                                       env_kwargs={"primitives": "placeholder", "max_episode_steps": 300},
                                       log=lambda line: None)
    for row in result["speed_vs_weight"]:
        assert row["falls"] == 1 and row["mean_length"] < 300
    jog_failure.write_summary(result, tmp_path / "summary.md", "the command")
    assert "| 1/1 |" in (tmp_path / "summary.md").read_text()


def test_over_seeds_gives_the_mean_and_the_95_percent_t_interval_of_the_seeds():
    records = {f"seed_{k}": {"speed": {"mean": v}, "mean_return": r, "falls": f}
               for k, (v, r, f) in enumerate([(1.0, 10.0, 0), (2.0, 20.0, 1), (3.0, 30.0, 2)])}
    o = jog_failure.over_seeds(records)
    # three seeds: t(2) = 4.303, sample std 1 (speeds) and 10 (returns), over sqrt(3)
    assert o["seeds"] == ["seed_0", "seed_1", "seed_2"] and o["falls"] == 3
    assert o["speed_mean"] == pytest.approx(2.0) and o["speed_ci95"] == pytest.approx(4.303 / 3 ** 0.5)
    assert o["return_mean"] == pytest.approx(20.0) and o["return_ci95"] == pytest.approx(43.03 / 3 ** 0.5)
    one = jog_failure.over_seeds({"seed_0": records["seed_0"]})
    assert one["speed_mean"] == 1.0 and one["speed_ci95"] == 0.0
    assert jog_failure.best_of(records) == "seed_2" and jog_failure.best_of({}) is None


def test_several_flat_checkpoints_are_each_measured_and_summed_over(tmp_path):
    """Two flat policies (the shipped walker primitives stand in for two flat jog seeds): each
    gets its row, the best by return feeds the joint-velocity comparison, and the summary has
    the over-seeds row with its interval."""
    flats = [ROOT / "training/checkpoints/walker_walk", ROOT / "training/checkpoints/walker_run"]
    result, runs, samples = jog_failure.measure([], flats, "hpc_drake/WalkerJog-v0", episodes=1, seed=7,
                                                weights=(0.0, 1.0),
                                                env_kwargs={"primitives": "placeholder", "max_episode_steps": 20},
                                                log=lambda line: None)
    assert list(result["flat"]) == ["walker_walk", "walker_run"]
    returns = {name: r["mean_return"] for name, r in result["flat"].items()}
    assert result["best_flat"] == max(returns, key=returns.get)
    np.testing.assert_array_equal(samples["flat SAC jog"], runs[f"flat SAC {result['best_flat']}"]["joint_velocities"])
    o = result["over_seeds"]["flat"]
    assert o["speeds"] == [result["flat"][k]["speed"]["mean"] for k in ("walker_walk", "walker_run")]
    assert o["speed_mean"] == pytest.approx(np.mean(o["speeds"])) and o["speed_ci95"] > 0
    assert "meta" not in result["over_seeds"]
    jog_failure.write_summary(result, tmp_path / "summary.md", "the command")
    summary = (tmp_path / "summary.md").read_text()
    assert "| flat SAC walker_walk |" in summary and "| flat SAC walker_run |" in summary
    assert f"| flat SAC | walker_walk, walker_run | {o['speed_mean']:.2f} +- {o['speed_ci95']:.2f} |" in summary


def test_measure_refuses_two_checkpoints_of_one_kind_with_one_run_name_before_any_episode():
    walk = ROOT / "training/checkpoints/walker_walk"
    with pytest.raises(ValueError, match="--flat: two checkpoints share a run name"):
        jog_failure.measure([], [walk, walk], "no/such-env", episodes=1, seed=7)  # raised before the env is made


@pytest.mark.parametrize("argv, match", [
    (["--meta", "no/such/dir"], "no/such/dir: not a policy checkpoint"),
    (["--flat", str(ROOT / "training/checkpoints/walker_walk"), "no/flat/seed"], "no/flat/seed: not a policy checkpoint"),
    (["--flat", str(ROOT / "training/checkpoints/walker_walk"), str(ROOT / "training/checkpoints/walker_walk")],
     "--flat: two checkpoints share a run name (walker_walk, walker_walk)"),
    (["--weights", "0,0.5"], "--weights must lie in [0, 1] and include 0 and 1"),
    (["--weights", "0,x,1"], "--weights must be comma-separated numbers"),
    (["--episodes", "0"], "episodes must be a whole number >= 1"),
])
def test_bad_input_gives_one_line_errors_before_any_episode(argv, match, capsys, tmp_path):
    assert jog_failure.main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1
