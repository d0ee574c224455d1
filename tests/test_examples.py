"""examples/: they run as documented (short durations)."""

import importlib.util
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_embed_controller_runs_and_its_weights_are_on_the_simplex(capsys):
    result = _load("embed_controller").main(seconds=1.0)
    weights = result["weights"]
    assert weights.shape == (21, 2)  # logged every 50 ms over [0, 1] s: picking, placing
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=1e-9)
    assert (weights >= 0).all()
    assert result["placed"] in (True, False) and np.isfinite(result["xy_error"])
    assert "box placed = " in capsys.readouterr().out
