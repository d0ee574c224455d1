"""hpc_drake.composition.compose: hand-worked values, properties, errors, numpy == torch."""

import math

import numpy as np
import pytest
import torch

from hpc_drake.composition import compose

SIX, SEVEN = list(range(6)), list(range(7))  # reaching covers dims 0-5, grasping 0-6


# --- hand-worked cases ----------------------------------------------------------------------
# Primitive R (6 dims): mu = 1, s = 1.  Primitive G (7 dims): mu = 4 (dims 0-5) and 2 (dim 6),
# s = 2.  Raw weights (1, 3) -> normalised w = (0.25, 0.75).
R_MEAN, R_STD = np.ones(6), np.ones(6)
G_MEAN, G_STD = np.r_[np.full(6, 4.0), 2.0], np.full(7, 2.0)
W = np.array([1.0, 3.0])


def test_hpc_six_plus_seven_by_hand():
    mean, std = compose([R_MEAN, G_MEAN], [R_STD, G_STD], W, [SIX, SEVEN], 7, "hpc")
    # dims 0-5: C_j = {R, G}, W_j = 1. precisions w/s^2: R 0.25/1 = 0.25, G 0.75/4 = 0.1875,
    #   sum 0.4375; weighted means 0.25*1 + 0.1875*4 = 1.0
    #   mean = 1 * 1.0 / 0.4375 = 16/7, var = 1 / 0.4375 = 16/7
    # dim 6: C_j = {G}, W_j = 0.75. precision 0.1875; weighted mean 0.1875*2 = 0.375
    #   mean = 0.75 * 0.375 / 0.1875 = 1.5, var = 0.75 / 0.1875 = 4
    np.testing.assert_allclose(mean, [16 / 7] * 6 + [1.5], rtol=1e-12)
    np.testing.assert_allclose(std, [math.sqrt(16 / 7)] * 6 + [2.0], rtol=1e-12)


def test_mcp_six_plus_seven_by_hand():
    mean, std = compose([R_MEAN, G_MEAN], [R_STD, G_STD], W, [SIX, SEVEN], 7, "mcp", pad_std=100.0)
    # dims 0-5: no padding, W_j plays no role: mean 1.0 / 0.4375 = 16/7, var 1 / 0.4375
    # dim 6: R is padded (mean 0, std 100): precision 0.25/100^2 = 2.5e-5
    #   denominator 0.1875 + 2.5e-5, numerator 0.1875*2 + 2.5e-5*0 = 0.375
    den6 = 0.1875 + 0.25 / 100.0**2
    np.testing.assert_allclose(mean, [16 / 7] * 6 + [0.375 / den6], rtol=1e-12)
    np.testing.assert_allclose(std, [math.sqrt(16 / 7)] * 6 + [math.sqrt(1 / den6)], rtol=1e-12)


def test_binary_six_plus_seven_by_hand():
    # argmax of (0.25, 0.75) is G: w = (0, 1); G covers every dim with W_j = 1 -> G unchanged
    mean, std = compose([R_MEAN, G_MEAN], [R_STD, G_STD], W, [SIX, SEVEN], 7, "binary")
    np.testing.assert_allclose(mean, G_MEAN)
    np.testing.assert_allclose(std, G_STD)
    # weights (3, 1) choose R: dims 0-5 are R's, dim 6 (not R's) gets mean 0, std 1
    mean, std = compose([R_MEAN, G_MEAN], [R_STD, G_STD], [3.0, 1.0], [SIX, SEVEN], 7, "binary")
    np.testing.assert_allclose(mean, [1.0] * 6 + [0.0])
    np.testing.assert_allclose(std, [1.0] * 6 + [1.0])


@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
def test_single_primitive_is_scattered_unchanged(rule):
    # one primitive covering composite dims (2, 0, 1): its dims land there, weight 5 -> w = 1
    mean, std = compose([np.array([7.0, 8.0, 9.0])], [np.array([0.1, 0.2, 0.3])], [5.0], [[2, 0, 1]], 3, rule)
    np.testing.assert_allclose(mean, [8.0, 9.0, 7.0])
    np.testing.assert_allclose(std, [0.2, 0.3, 0.1])


@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
def test_equal_primitives_give_the_same_gaussian(rule):
    # two identical primitives, weights (0.2, 0.8): precisions 0.2/s^2 + 0.8/s^2 = 1/s^2, so
    # mean = W_j * mu = mu and var = W_j * s^2 = s^2 (W_j = 1, both cover every dim)
    mu, s = np.array([0.5, -1.0, 2.0]), np.array([0.3, 1.0, 2.0])
    mean, std = compose([mu, mu], [s, s], [0.2, 0.8], [[0, 1, 2], [0, 1, 2]], 3, rule)
    np.testing.assert_allclose(mean, mu, rtol=1e-12)
    np.testing.assert_allclose(std, s, rtol=1e-12)


def test_hpc_dim_whose_covering_weights_are_zero_gets_mean_0_std_1():
    # G has weight 0: dim 6 (only G covers it) has W_6 = 0 -> mean 0, std 1; dims 0-5 are R's
    mean, std = compose([R_MEAN * 3, G_MEAN], [R_STD * 0.5, G_STD], [1.0, 0.0], [SIX, SEVEN], 7, "hpc")
    np.testing.assert_allclose(mean, [3.0] * 6 + [0.0])
    np.testing.assert_allclose(std, [0.5] * 6 + [1.0])


def test_hpc_gripper_mean_is_scaled_by_the_covering_weight():
    # the paper's point: dim 6 keeps G's std but its mean is scaled by W_6 = w_G
    for w_g in (0.1, 0.5, 0.9):
        mean, std = compose([R_MEAN, G_MEAN], [R_STD, G_STD], [1 - w_g, w_g], [SIX, SEVEN], 7)
        assert mean[6] == pytest.approx(w_g * 2.0)
        assert std[6] == pytest.approx(2.0)


# --- properties over random inputs ------------------------------------------------------------
def _random_case(rng, batch=None):
    dim = int(rng.integers(2, 8))
    num = int(rng.integers(1, 5))
    indices = [list(rng.permutation(dim)[: rng.integers(1, dim + 1)]) for _ in range(num)]
    indices[0] = list(rng.permutation(dim))  # primitive 0 covers everything: no uncovered dim
    shape = () if batch is None else (batch,)
    means = [rng.normal(0, 2, shape + (len(ix),)) for ix in indices]
    stds = [np.exp(rng.normal(0, 1, shape + (len(ix),))) for ix in indices]
    weights = rng.uniform(0.01, 1.0, shape + (num,))
    return means, stds, weights, indices, dim


@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
def test_permutation_invariance(rule):
    rng = np.random.default_rng(0)
    for _ in range(100):
        means, stds, weights, indices, dim = _random_case(rng)
        order = rng.permutation(len(means))
        a = compose(means, stds, weights, indices, dim, rule)
        b = compose([means[i] for i in order], [stds[i] for i in order], weights[order],
                    [indices[i] for i in order], dim, rule)
        np.testing.assert_allclose(a[0], b[0], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(a[1], b[1], rtol=1e-10)


def test_hpc_primitive_with_weight_one_is_returned_unchanged():
    rng = np.random.default_rng(1)
    for _ in range(100):
        means, stds, weights, indices, dim = _random_case(rng)
        weights = np.zeros(len(means))
        weights[0] = 1.0  # primitive 0 covers every dim, in a random order
        mean, std = compose(means, stds, weights, indices, dim, "hpc")
        np.testing.assert_allclose(mean[indices[0]], means[0], rtol=1e-12)
        np.testing.assert_allclose(std[indices[0]], stds[0], rtol=1e-12)


def test_mcp_with_large_pad_a_dim_covered_once_takes_its_mean():
    rng = np.random.default_rng(2)
    for _ in range(100):
        means, stds, weights, indices, dim = _random_case(rng)
        # make dim j covered only by primitive 0
        j = indices[0][0]
        indices = [indices[0]] + [[d for d in ix if d != j] or [d for d in indices[0] if d != j][:1] for ix in indices[1:]]
        means = [means[0]] + [rng.normal(0, 2, len(ix)) for ix in indices[1:]]
        stds = [stds[0]] + [np.exp(rng.normal(0, 1, len(ix))) for ix in indices[1:]]
        mean, _ = compose(means, stds, weights, indices, dim, "mcp", pad_std=1e6)
        assert mean[j] == pytest.approx(means[0][0], rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
def test_std_is_positive_and_finite_even_for_extreme_inputs(rule):
    rng = np.random.default_rng(3)
    for _ in range(100):
        means, stds, weights, indices, dim = _random_case(rng, batch=4)
        stds = [s * 10.0 ** rng.uniform(-4, 4) for s in stds]
        weights = weights * (rng.uniform(size=weights.shape) > 0.5)  # some exact zeros
        weights[:, 0] += 1e-9
        mean, std = compose(means, stds, weights, indices, dim, rule)
        assert np.isfinite(mean).all() and np.isfinite(std).all() and (std > 0).all()


@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
def test_batched_equals_row_by_row(rule):
    rng = np.random.default_rng(4)
    means, stds, weights, indices, dim = _random_case(rng, batch=5)
    mean, std = compose(means, stds, weights, indices, dim, rule)
    for b in range(5):
        row = compose([m[b] for m in means], [s[b] for s in stds], weights[b], indices, dim, rule)
        np.testing.assert_allclose(mean[b], row[0], rtol=1e-12)
        np.testing.assert_allclose(std[b], row[1], rtol=1e-12)
    # unbatched weights apply to every row
    mean, _ = compose(means, stds, weights[0], indices, dim, rule)
    row = compose([m[3] for m in means], [s[3] for s in stds], weights[0], indices, dim, rule)
    np.testing.assert_allclose(mean[3], row[0], rtol=1e-12)


@pytest.mark.parametrize("zero_weights", [False, True])  # torch has a fast path for weights > 0
@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
def test_numpy_and_torch_agree(rule, zero_weights):
    rng = np.random.default_rng(5)
    for _ in range(30):
        means, stds, weights, indices, dim = _random_case(rng, batch=8)
        if zero_weights:
            weights[:3, 1:] = 0.0  # zero-weight coverage on a few rows
        ref = compose(means, stds, weights, indices, dim, rule)
        for dtype, tol in ((torch.float64, 1e-12), (torch.float32, 1e-6)):
            t = compose([torch.tensor(m, dtype=dtype) for m in means], [torch.tensor(s, dtype=dtype) for s in stds],
                        torch.tensor(weights, dtype=dtype), indices, dim, rule)
            assert isinstance(t[0], torch.Tensor) and t[0].dtype == dtype and t[0].shape == (8, dim)
            # float32 rounds the inputs themselves at ~6e-8 relative
            np.testing.assert_allclose(t[0].numpy(), ref[0], rtol=tol * 10, atol=tol)
            np.testing.assert_allclose(t[1].numpy(), ref[1], rtol=tol * 10, atol=tol)


@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
def test_torch_gradients_are_finite_including_zero_weight_coverage(rule):
    rng = np.random.default_rng(6)
    means, stds, weights, indices, dim = _random_case(rng, batch=6)
    weights[0, 1:] = 0.0
    weights[1, :] = [1.0] + [0.0] * (len(means) - 1)
    m = [torch.tensor(x, requires_grad=True) for x in means]
    s = [torch.tensor(x, requires_grad=True) for x in stds]
    w = torch.tensor(weights, requires_grad=True)
    mean, std = compose(m, s, w, indices, dim, rule)
    (mean.sum() + std.sum()).backward()
    for x in (*m, *s, w):
        assert x.grad is not None and torch.isfinite(x.grad).all()


def test_torch_zero_weight_coverage_has_finite_gradients():
    m = [torch.ones(6, requires_grad=True), torch.ones(7, requires_grad=True)]
    s = [torch.ones(6, requires_grad=True), torch.ones(7, requires_grad=True)]
    w = torch.tensor([1.0, 0.0], requires_grad=True)
    mean, std = compose(m, s, w, [SIX, SEVEN], 7)
    assert mean[6].item() == 0.0 and std[6].item() == 1.0
    (mean.sum() + std.sum()).backward()
    assert all(torch.isfinite(x.grad).all() for x in (*m, *s, w))


def test_float32_subnormal_weight_composes_as_in_float64():
    """A saturated float32 softmax gives weights below the smallest normal float (3e-42): a dim
    covered by such a weight alone keeps its primitive's std, as float64 composes it."""
    means = [np.linspace(-0.5, 0.5, 6), np.linspace(-1.0, 1.0, 7), np.array([0.3])]
    stds = [np.full(6, 0.57), np.full(7, 0.37), np.array([0.53])]
    weights = np.array([9.4e-32, 3.0e-42, 1.0])
    indices = [SIX, SEVEN, [2]]
    want_mean, want_std = compose(means, stds, weights, indices, 7)
    got_mean, got_std = compose([torch.tensor(m, dtype=torch.float32) for m in means],
                                [torch.tensor(s, dtype=torch.float32) for s in stds],
                                torch.tensor(weights, dtype=torch.float32), indices, 7)
    assert 0 < float(torch.tensor(3.0e-42, dtype=torch.float32)) < torch.finfo(torch.float32).tiny
    np.testing.assert_allclose(got_std.numpy(), want_std, rtol=1e-2)  # the subnormal carries 2 digits
    assert got_std[6].item() == pytest.approx(0.37, rel=1e-2)
    np.testing.assert_allclose(got_mean.numpy(), want_mean, atol=1e-6)


def test_torch_log_space_path_has_finite_gradients_where_no_weight_covers_a_dim():
    """A saturated weight actor (placing_bin's auxiliary run at 4.5k steps): one weight so small
    that eq. (2)'s direct arithmetic would leave float32, so the log-space path composes, and the
    gripper's only owner at weight 0. Its std is 1 there, and the gradient (which `where` sends
    as 0 into the branch it drops) must not become sqrt'(0) x 0 = NaN."""
    m = [torch.zeros(6, requires_grad=True), torch.zeros(7, requires_grad=True), torch.zeros(1, requires_grad=True)]
    s = [torch.full((6,), 0.3, requires_grad=True), torch.full((7,), 0.3, requires_grad=True),
         torch.full((1,), 0.3, requires_grad=True)]
    logits = torch.tensor([0.0, -torch.inf, -95.0], requires_grad=True)  # softmax: 1, 0, ~5e-42 (subnormal)
    w = torch.softmax(logits, -1)
    assert w[1] == 0 and 0 < w[2] < torch.finfo(torch.float32).tiny
    mean, std = compose(m, s, w, [SIX, SEVEN, [2]], 7)
    assert mean[6].item() == 0.0 and std[6].item() == 1.0
    (mean.sum() + std.sum()).backward()
    assert all(torch.isfinite(x.grad).all() for x in (*m, *s))
    assert torch.isfinite(logits.grad[[0, 2]]).all()


@pytest.mark.parametrize("rule", ["hpc", "mcp"])
def test_torch_gradcheck(rule):
    rng = np.random.default_rng(7)
    means, stds, weights, indices, dim = _random_case(rng, batch=3)
    inputs = [torch.tensor(x, requires_grad=True) for x in (*means, *stds, weights)]
    num = len(means)

    def f(*xs):
        return compose(list(xs[:num]), list(xs[num:2 * num]), xs[-1], indices, dim, rule)

    assert torch.autograd.gradcheck(f, inputs)


def test_torch_output_on_the_input_dtype_and_mixed_inputs():
    mean, std = compose([torch.ones(6), np.ones(7)], [torch.ones(6), np.ones(7)], [0.5, 0.5], [SIX, SEVEN], 7)
    assert mean.dtype == torch.float32 and std.dtype == torch.float32


# --- bad input ------------------------------------------------------------------------------
GOOD = dict(means=[R_MEAN, G_MEAN], stds=[R_STD, G_STD], weights=W, action_indices=[SIX, SEVEN], action_dim=7)


def _with(**changes):
    return {**GOOD, **changes}


BAD = {
    "negative weight": (_with(weights=np.array([-1.0, 2.0])), "weights must be finite and >= 0"),
    "NaN weight": (_with(weights=np.array([np.nan, 2.0])), "weights must be finite"),
    "infinite weight": (_with(weights=np.array([np.inf, 2.0])), "weights must be finite"),
    "all-zero weights": (_with(weights=np.zeros(2)), "all zero"),
    "zero std": (_with(stds=[np.zeros(6), G_STD]), "stds must be finite and > 0"),
    "negative std": (_with(stds=[-R_STD, G_STD]), "stds must be finite and > 0"),
    "NaN std": (_with(stds=[R_STD * np.nan, G_STD]), "stds must be finite"),
    "NaN mean": (_with(means=[R_MEAN * np.nan, G_MEAN]), "means contain NaN"),
    "mean/std shape mismatch": (_with(stds=[np.ones(5), G_STD]), r"stds\[0\] has shape"),
    "mean size vs indices": (_with(means=[np.ones(5), G_MEAN], stds=[np.ones(5), G_STD]), r"means\[0\] has shape"),
    "weights size": (_with(weights=np.ones(3)), "weights have shape"),
    "weights batch mismatch": (_with(weights=np.ones((4, 2))), "batch shape"),
    "batch mismatch between primitives": (
        _with(means=[np.ones((3, 6)), np.ones((2, 7))], stds=[np.ones((3, 6)), np.ones((2, 7))]), "batch shape"),
    "too few means": (_with(means=[R_MEAN]), "2 primitives in action_indices but 1 means"),
    "uncovered dim": (_with(action_dim=8), r"dims \[7\] are covered by no primitive"),
    "index out of range": (_with(action_indices=[SIX, list(range(1, 8))]), "out of range"),
    "duplicate index": (_with(action_indices=[[0, 1, 2, 3, 4, 4], SEVEN]), "duplicate"),
    "empty primitive": (_with(action_indices=[[], SEVEN], means=[np.ones(0), G_MEAN], stds=[np.ones(0), G_STD]),
                        "covers no action dim"),
    "non-integer index": (_with(action_indices=[[0, 1, 2, 3, 4, 5.0], SEVEN]), "not an integer"),
    "bad action_dim": (_with(action_dim=0), "action_dim must be a positive integer"),
    "no primitives": (_with(means=[], stds=[], weights=np.ones(0), action_indices=[]), "empty"),
}


@pytest.mark.parametrize("case", list(BAD))
@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_bad_input_raises_value_error(case, backend):
    kwargs, message = BAD[case]
    if backend == "torch":
        kwargs = dict(kwargs, means=[torch.as_tensor(m) for m in kwargs["means"]],
                      stds=[torch.as_tensor(s) for s in kwargs["stds"]], weights=torch.as_tensor(kwargs["weights"]))
    with pytest.raises(ValueError, match=message):
        compose(**kwargs)


def test_unknown_rule_and_bad_pad_std():
    with pytest.raises(ValueError, match="unknown composition rule 'poe'"):
        compose(**GOOD, rule="poe")
    with pytest.raises(ValueError, match="pad_std"):
        compose(**GOOD, rule="mcp", pad_std=0.0)


# --- the ends of the float range: valid, finite inputs compose as their rescaled selves --------
# Equation (2) is invariant to the weights' scale (they are normalised) and equivariant to the
# stds' (s -> c s gives std -> c std, the mean unchanged). Weights near the float maximum
# overflowed their sum, and stds below ~1e-154 (above ~1e154) squared to 0 (inf): the
# result was mean 0, std 1 on every dim.
@pytest.mark.parametrize("backend", ["numpy", "torch"])
@pytest.mark.parametrize("rule", ["hpc", "mcp", "binary"])
@pytest.mark.parametrize("weight_scale, std_scale", [(5e307, 1.0), (1.0, 1e-160), (1.0, 1e160),
                                                     (1e-300, 1.0), (1e300, 1e-170)])
def test_compose_is_scale_equivariant_to_the_ends_of_the_float_range(backend, rule, weight_scale, std_scale):
    means, stds = [R_MEAN, G_MEAN], [R_STD, G_STD]
    mean, std = compose(means, stds, W, [SIX, SEVEN], 7, rule)
    scaled_stds = [s * std_scale for s in stds]
    weights = W * weight_scale
    if backend == "torch":
        means, scaled_stds, weights = ([torch.tensor(m) for m in means], [torch.tensor(s) for s in scaled_stds],
                                       torch.tensor(weights))
    with np.errstate(all="ignore"):  # the direct arithmetic may overflow before the rescaled one runs
        got_mean, got_std = compose(means, scaled_stds, weights, [SIX, SEVEN], 7, rule, pad_std=100.0 * std_scale)
    got_mean, got_std = np.asarray(got_mean), np.asarray(got_std)
    expected_std = std * std_scale
    if rule == "binary":  # the dim the chosen primitive does not cover keeps std 1
        expected_std = np.where(std == 1.0, 1.0, expected_std)
    np.testing.assert_allclose(got_mean, mean, rtol=1e-12)
    np.testing.assert_allclose(got_std, expected_std, rtol=1e-12)


def test_float32_torch_stds_at_the_end_of_their_range():
    """float32 squares a std of 1e-25 to 0: the same rescaling, within float32 rounding."""
    mean, std = compose([R_MEAN, G_MEAN], [R_STD, G_STD], W, [SIX, SEVEN], 7)
    stds = [torch.tensor(s * 1e-25, dtype=torch.float32) for s in (R_STD, G_STD)]
    means = [torch.tensor(m, dtype=torch.float32, requires_grad=True) for m in (R_MEAN, G_MEAN)]
    weights = torch.tensor(W, dtype=torch.float32, requires_grad=True)
    got_mean, got_std = compose(means, stds, weights, [SIX, SEVEN], 7)
    np.testing.assert_allclose(got_mean.detach().numpy(), mean, rtol=1e-5)
    np.testing.assert_allclose(got_std.detach().numpy() / 1e-25, std, rtol=1e-5)
    (got_mean.sum() + got_std.sum()).backward()
    assert torch.isfinite(weights.grad).all() and all(torch.isfinite(m.grad).all() for m in means)


def test_rescaled_path_keeps_a_dim_without_weight_at_mean_0_std_1():
    with np.errstate(all="ignore"):
        mean, std = compose([R_MEAN, G_MEAN], [R_STD * 1e-160, G_STD * 1e-160], [1.0, 0.0], [SIX, SEVEN], 7)
    np.testing.assert_allclose(mean, np.r_[np.ones(6), 0.0])
    np.testing.assert_allclose(std, np.r_[np.full(6, 1e-160), 1.0])
