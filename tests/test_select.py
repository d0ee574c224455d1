"""rl.select: the choice among training seeds on selection episodes, the report on held-out ones,
for tasks with success and for those without (the locomotion tasks: return and speed)."""

from __future__ import annotations

import pytest

from hpc_drake.rl import select


def _runs(tmp_path, names=("seed_0", "seed_1")):
    dirs = []
    for name in names:
        for which in ("best", "last"):
            (tmp_path / name / which).mkdir(parents=True)
            (tmp_path / name / which / "policy.json").write_text("{}")
        (tmp_path / name / "progress.csv").write_text("env_steps,q,q_max,q_bound\n10,1.0,2.0,4.0\n")
        dirs.append(tmp_path / name)
    return dirs


def _result(seed, success, ret, speed=None):
    result = {"episodes": 1, "seed": seed, "success_rate": success, "mean_return": ret, "mean_length": 10.0}
    if speed is not None:
        result["speed"] = {"mean": speed, "episode_std": 0.0, "within_episode_std": 0.1, "episode_means": [speed]}
    return result


def test_the_better_export_per_seed_then_the_best_seed_is_shipped(tmp_path, monkeypatch):
    runs = _runs(tmp_path)
    scores = {  # (selection, held-out) success of each export
        "seed_0/best": (0.5, 0.4), "seed_0/last": (0.9, 0.8),
        "seed_1/best": (0.7, 0.9), "seed_1/last": (0.6, 0.1),
    }

    def fake(directory, episodes, seed):
        key = "/".join(str(directory).split("/")[-2:])
        selection, held_out = scores[key]
        return _result(seed, selection if seed == select.SELECTION_SEED else held_out, 0.0)

    monkeypatch.setattr(select, "evaluate_checkpoint", fake)
    report = select.select("picking", runs, 1, 1)
    assert [r["which"] for r in report["runs"]] == ["last", "best"]
    assert report["shipped"].endswith("seed_0/last")  # 0.9 on selection, not the held-out 0.9 of seed 1
    assert report["held_out_success"] == {"mean": pytest.approx(0.85), "min": 0.8, "max": 0.9, "per_seed": [0.8, 0.9]}
    assert report["runs"][0]["q_over_bound"] == {"q": 0.25, "q_max": 0.5}


def test_a_task_without_success_is_chosen_on_return_and_reports_speed(tmp_path, monkeypatch):
    runs = _runs(tmp_path)
    returns = {"seed_0/best": 1900.0, "seed_0/last": 2000.0, "seed_1/best": 2100.0, "seed_1/last": 1000.0}

    def fake(directory, episodes, seed):
        key = "/".join(str(directory).split("/")[-2:])
        return {**_result(seed, None, returns[key], speed=returns[key] / 800),
                "outcomes": {"time limit": 1} if key == "seed_1/best" else {"ended": 1}}

    monkeypatch.setattr(select, "evaluate_checkpoint", fake)
    report = select.select("cheetah_jog", runs, 1, 1)
    # how the held-out episodes ended (a fall ends the episode: "ended") is kept per seed
    assert [r["held_out"]["outcomes"] for r in report["runs"]] == [{"ended": 1}, {"time limit": 1}]
    assert report["shipped"].endswith("seed_1/best")
    assert "held_out_success" not in report
    assert report["held_out_return"]["per_seed"] == [2000.0, 2100.0]
    assert report["held_out_speed"]["per_seed"] == [2.5, 2.625]
    assert report["runs"][1]["held_out"]["speed"]["mean"] == 2.625


def test_a_run_without_exports_is_refused_before_any_evaluation(tmp_path, monkeypatch):
    runs = _runs(tmp_path)
    (tmp_path / "seed_2").mkdir()  # curves only: its policies were not kept
    evaluated = []
    monkeypatch.setattr(select, "evaluate_checkpoint", lambda *args: evaluated.append(args))
    with pytest.raises(FileNotFoundError, match="seed_2: no exported policy"):
        select.select("picking", [*runs, tmp_path / "seed_2"], 1, 1)
    assert evaluated == []
