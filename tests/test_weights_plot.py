"""The weight plot of one episode (hpc_drake/weights_plot.py): which weights a meta-mode env
reports, a plot that refuses weights of the wrong shape, and `hpc-drake evaluate --weights-plot`."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from hpc_drake import demo, weights_plot
from hpc_drake.rl import evaluate


def _evaluate(argv) -> int:
    parser = argparse.ArgumentParser()
    evaluate.add_arguments(parser)
    return evaluate.run(parser.parse_args([str(a) for a in argv]))


def test_the_panels_of_pick_and_place_are_level_3_then_each_compound_child(envs):
    env = envs("hpc_drake/PickAndPlace-v0", mode="meta", primitives="scripted")
    assert weights_plot.weight_panels(env) == [
        ("weights", "pick_and_place", ("picking", "placing")),
        ("picking_weights", "picking", ("reaching", "grasping")),
        ("placing_weights", "placing", ("reaching", "releasing")),
    ]
    # the demo's panels are the same info keys over the same names
    assert [(k, n) for k, _, n in demo.WEIGHT_PANELS] == [(k, n) for k, _, n in weights_plot.weight_panels(env)]


def test_a_flat_env_has_no_weights_to_plot(envs):
    with pytest.raises(ValueError, match="no composition weights"):
        weights_plot.weight_panels(envs("hpc_drake/Picking-v0", mode="flat"))


def test_weights_of_the_wrong_shape_are_refused(tmp_path):
    panels = [("weights", "picking", ("reaching", "grasping"))]
    with pytest.raises(ValueError, match=r"weights\['weights'\] has shape \(4, 3\), expected \(steps, 2\)"):
        weights_plot.plot_weight_panels({"weights": np.zeros((4, 3))}, panels, tmp_path / "w.png", "t")
    assert not (tmp_path / "w.png").exists()


def test_evaluate_plots_episode_0s_weights_of_a_meta_policy(tmp_path, monkeypatch, capsys):
    drawn = {}
    plot = weights_plot.plot_weight_panels

    def spy(weights, panels, path, title, *args):
        drawn.update(weights=weights, panels=panels, title=title)
        plot(weights, panels, path, title, *args)

    monkeypatch.setattr(weights_plot, "plot_weight_panels", spy)
    out, result = tmp_path / "weights.png", tmp_path / "eval.json"
    assert _evaluate(["training/checkpoints/picking", "--episodes", 1, "--seed", 100000, "--weights-plot", out,
                      "--json", result, "--quiet"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert drawn["panels"] == [("weights", "picking", ("reaching", "grasping"))]
    w = drawn["weights"]["weights"]
    # one row per policy step of the evaluation's episode 0, each row the normalised weights
    assert w.shape == (json.loads(result.read_text())["mean_length"], 2)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-6)
    assert "seed 100000" in drawn["title"] and "success" in drawn["title"]


def test_evaluate_weights_plot_of_a_primitive_is_one_line_before_any_episode(tmp_path, capsys):
    out = tmp_path / "weights.png"
    assert _evaluate(["training/checkpoints/releasing", "--weights-plot", out]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs a meta-policy checkpoint" in err and "primitive" in err, err
    assert not out.exists()


def test_record_episode_is_the_evaluations_episode_with_its_weights(envs):
    """The recorded episode is the one evaluate_policy runs on the same seed (same return and
    length), and its weights are the env's normalised ones, one row per step."""
    from hpc_drake.rl.evaluate import evaluate_policy

    env = envs("hpc_drake/Picking-v0", mode="meta", primitives="scripted", deterministic=True)

    def policy(obs):
        return np.array([0.3, 0.7], np.float32)

    recorded = weights_plot.record_episode(env, policy, 100000, weights_plot.weight_panels(env))
    evaluated = evaluate_policy(env, policy, 1, 100000)
    assert recorded.steps == evaluated["mean_length"] == len(recorded.observations)
    assert recorded.episode_return == pytest.approx(evaluated["returns"][0], abs=1e-9)
    assert recorded.weights["weights"].shape == (recorded.steps, 2)
    np.testing.assert_allclose(recorded.weights["weights"], np.tile([0.3, 0.7], (recorded.steps, 1)), atol=1e-6)
    assert recorded.truncated == (recorded.steps >= env.unwrapped.max_episode_steps and not recorded.info["is_success"])
