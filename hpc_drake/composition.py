"""Composition of primitives' pre-tanh Gaussians: the paper's equation (2), numpy and torch.

Each primitive i proposes a diagonal Gaussian N(mu_i, s_i^2) over its own action dims
`action_indices[i]` of the composite action (size `action_dim`); the meta-policy gives
non-negative weights, normalised to w (sum 1) here. For each composite dim j, C_j is the set
of primitives covering j and W_j = sum_{i in C_j} w_i.

- "hpc" (the paper's eq. 2):
      mean_j  = W_j * sum_{i in C_j} w_i mu_ij / s_ij^2  /  sum_{i in C_j} w_i / s_ij^2
      std_j^2 = W_j / sum_{i in C_j} w_i / s_ij^2
  A dim whose covering primitives all have weight 0 (W_j = 0; the weights as a whole are not
  all zero) is 0/0 in eq. (2). We give it mean 0, std 1: the limit of the mean as W_j -> 0 is
  0, and (0, 1) is exactly what "binary" gives a dim the chosen primitive does not cover, so
  "binary" is "hpc" with one-hot weights. The value is finite and its gradients are finite
  (zero) -- a meta-policy that puts no weight on any primitive covering a dim gets no
  preference for that dim.
- "mcp" (Peng et al. 2019, the ablation): every primitive is padded to all dims with mean 0,
  std `pad_std`, then
      mean_j  = sum_i w_i mu_ij / s_ij^2 / sum_i w_i / s_ij^2,   std_j^2 = 1 / sum_i w_i / s_ij^2.
- "binary" (the ablation): weights become one-hot at their argmax (ties: the first), then
  "hpc"; a dim the chosen primitive does not cover gets mean 0, std 1. The argmax has no
  gradient, so d(output)/d(weights) is zero under this rule.

numpy in -> numpy (float64) out; any torch tensor in -> torch out (dtype and device of the
first torch input), batched over a leading dim, differentiable w.r.t. means, stds and weights.
Both paths run the same vectorised arithmetic: the primitives' dims are concatenated (K = sum
of their sizes) and scattered onto the composite dims by a cached (K, action_dim) 0/1 matrix,
so there is no Python loop over the batch, and none over the primitives beyond concatenation.

Every valid input composes, to the ends of the float range: where the direct arithmetic
would overflow or underflow (weights whose sum overflows, stds whose squares leave the
floats: below about 1e-154 or above 1e154 in float64, 1e-19 and 1e19 in float32), the same
equations run with each dim's precisions w_i / s_i^2 scaled by their largest, in log space.
"""

from __future__ import annotations

import functools
import math
import numbers
from typing import Any, Sequence

import numpy as np
import torch

RULES = ("hpc", "mcp", "binary")


def _is_torch(x: Any) -> bool:
    return isinstance(x, torch.Tensor)


@functools.lru_cache(maxsize=256)
def _structure(action_indices: tuple[tuple[int, ...], ...], action_dim: int):
    """Checks the coverage structure once and returns its matrices (numpy, float64).

    owner (K,): which primitive each concatenated dim belongs to;
    scatter (K, D): 1 where concatenated dim k is composite dim j;
    coverage (P, D): 1 where primitive i covers composite dim j.
    """
    if isinstance(action_dim, bool) or not isinstance(action_dim, (int, np.integer)) or action_dim < 1:
        raise ValueError(f"action_dim must be a positive integer, got {action_dim!r}")
    if len(action_indices) == 0:
        raise ValueError("action_indices is empty: at least one primitive is needed")
    owner, columns = [], []
    coverage = np.zeros((len(action_indices), action_dim))
    for i, indices in enumerate(action_indices):
        if len(indices) == 0:
            raise ValueError(f"action_indices[{i}] is empty: primitive {i} covers no action dim")
        for j in indices:
            if isinstance(j, bool) or not isinstance(j, (int, np.integer)):
                raise ValueError(f"action_indices[{i}] holds {j!r}, not an integer index")
            if not 0 <= j < action_dim:
                raise ValueError(f"action_indices[{i}] holds index {j}, out of range for action_dim {action_dim}")
        if len(set(indices)) != len(indices):
            raise ValueError(f"action_indices[{i}] = {list(indices)} holds duplicate indices")
        owner += [i] * len(indices)
        columns += list(indices)
        coverage[i, list(indices)] = 1.0
    uncovered = np.flatnonzero(coverage.sum(0) == 0)
    if uncovered.size:
        raise ValueError(f"composite action dims {uncovered.tolist()} are covered by no primitive")
    scatter = np.zeros((len(owner), action_dim))
    scatter[np.arange(len(owner)), columns] = 1.0
    sizes = tuple(len(ix) for ix in action_indices)
    return np.array(owner), scatter, coverage, sizes


@functools.lru_cache(maxsize=256)
def _covers_everything(action_indices: tuple[tuple[int, ...], ...], action_dim: int) -> bool:
    """True when every primitive covers every dim: then W_j = 1 for every dim and rule."""
    return all(len(ix) == action_dim for ix in action_indices)


@functools.lru_cache(maxsize=256)
def _torch_structure(key, action_dim, dtype, device):
    owner, scatter, coverage, _ = _structure(key, action_dim)
    return (
        torch.as_tensor(owner, device=device),
        torch.as_tensor(scatter, dtype=dtype, device=device),
        torch.as_tensor(coverage, dtype=dtype, device=device),
    )


def _normalise_indices(action_indices) -> tuple[tuple[int, ...], ...]:
    """A hashable key (tuples of Python ints) for the structure cache."""
    try:
        key = tuple(map(tuple, action_indices))
    except TypeError:
        raise ValueError("action_indices must be a sequence of sequences of integers") from None
    # the cache compares keys with ==, where 5.0 == 5: let only real integers through
    if not all(type(j) is int for ix in key for j in ix):
        for i, ix in enumerate(key):
            for j in ix:
                if isinstance(j, bool) or not isinstance(j, (int, np.integer)):
                    raise ValueError(f"action_indices[{i}] holds {j!r}, not an integer index")
        key = tuple(tuple(int(j) for j in ix) for ix in key)
    return key


def compose(
    means: Sequence,
    stds: Sequence,
    weights,
    action_indices: Sequence[Sequence[int]],
    action_dim: int,
    rule: str = "hpc",
    pad_std: float = 100.0,
):
    """Compose P primitives' Gaussians into one over `action_dim` dims; returns (mean, std).

    means[i], stds[i]: shape (len(action_indices[i]),) or (B, len(action_indices[i]));
    weights: (P,) or (B, P), non-negative, not all zero (per row), normalised inside; unbatched
    weights with batched means apply to every row. See the module docstring for the rules.
    Raises ValueError naming the problem for bad input.
    """
    if rule not in RULES:
        raise ValueError(f"unknown composition rule {rule!r}; expected one of {RULES}")
    key = _normalise_indices(action_indices)
    owner, scatter, coverage, sizes = _structure(key, action_dim)
    num = len(sizes)
    if not isinstance(means, (list, tuple)) or not isinstance(stds, (list, tuple)):
        raise ValueError("means and stds must be lists (one array per primitive)")
    if len(means) != num or len(stds) != num:
        raise ValueError(
            f"{len(action_indices)} primitives in action_indices but {len(means)} means and {len(stds)} stds"
        )
    if rule == "mcp" and not (isinstance(pad_std, numbers.Real) and math.isfinite(pad_std) and pad_std > 0):
        raise ValueError(f"pad_std must be a positive finite number, got {pad_std!r}")
    use_torch = any(_is_torch(x) for x in (*means, *stds, weights))
    if use_torch:
        return _compose_torch(means, stds, weights, key, action_dim, sizes, rule, float(pad_std))
    means = [np.asarray(m, dtype=float) for m in means]
    stds = [np.asarray(s, dtype=float) for s in stds]
    weights = np.asarray(weights, dtype=float)
    _check_shapes(means, stds, weights, sizes)
    mu, s = np.concatenate(means, -1), np.concatenate(stds, -1)
    _check_values(bool(np.isfinite(mu).all()), bool(((s > 0) & (s < np.inf)).all()),
                  bool(((weights >= 0) & (weights < np.inf)).all()), bool((weights.max(-1) > 0).all()))
    return compose_arrays(mu, s, weights, key, action_dim, rule, pad_std)


def compose_arrays(mu: np.ndarray, s: np.ndarray, weights: np.ndarray, action_indices, action_dim: int,
                   rule: str = "hpc", pad_std: float = 100.0):
    """compose()'s numpy arithmetic on inputs already checked: the primitives' means and stds
    concatenated in primitive order (mu, s: (K,) or (B, K)), weights (P,) or (B, P), not
    normalised, `action_indices` as a tuple of tuples (checked by compose). compose() checks
    its inputs, then calls this; GaussianComposer calls it directly on every policy step and
    falls back to compose() (for its error message) only when a cheap check of its inputs fails."""
    owner, scatter, coverage, _ = _structure(action_indices, action_dim)
    w = _normalised_weights(weights)
    if rule == "binary":
        w = np.eye(len(coverage))[np.argmax(w, -1)]
    precision = w[..., owner] / (s * s)  # each concatenated dim's weight / variance
    numer, denom = (precision * mu) @ scatter, precision @ scatter
    if rule == "mcp":
        denom = denom + (w @ (1.0 - coverage)) / (pad_std * pad_std)
        if not _in_range(numer, denom, None):
            return _compose_in_log_space(mu, s, w, action_indices, action_dim, rule, pad_std)
        return numer / denom, np.sqrt(1.0 / denom)
    covered_weight = w @ coverage  # W_j
    if not _in_range(numer, denom, covered_weight):
        return _compose_in_log_space(mu, s, w, action_indices, action_dim, rule, pad_std)
    if (denom > 0).all():
        return covered_weight * numer / denom, np.sqrt(covered_weight / denom)
    ok = denom > 0
    safe = np.where(ok, denom, 1.0)
    mean = np.where(ok, covered_weight * numer / safe, 0.0)
    var = np.where(ok, covered_weight / safe, 1.0)
    return mean, np.sqrt(var)


def _normalised_weights(weights: np.ndarray) -> np.ndarray:
    """weights / their sum; a sum that overflows (finite weights near the float maximum) is
    avoided by dividing by the largest weight first."""
    total = weights.sum(-1, keepdims=True)
    if np.isfinite(total).all():
        return weights / total
    scaled = weights / weights.max(-1, keepdims=True)
    return scaled / scaled.sum(-1, keepdims=True)


def _in_range(numer, denom, covered_weight) -> bool:
    """True when the direct arithmetic of equation (2) stayed inside the floats: nothing
    overflowed, and every dim with weight (W_j > 0; every dim for "mcp") kept a normal
    precision sum. Finite inputs break this only at the ends of the range (a std below about
    1e-154 squares to 0, one above 1e154 to inf); _compose_in_log_space handles those."""
    # one check for inf and NaN (a false alarm, two sums overflowing, only takes the slow path)
    if not math.isfinite(numer.sum() + denom.sum()):
        return False
    tiny = np.finfo(denom.dtype).tiny
    if denom.min() >= tiny:
        return True
    return covered_weight is not None and bool(((denom >= tiny) | (covered_weight <= 0)).all())


def _compose_in_log_space(mu, s, w, action_indices, action_dim: int, rule: str, pad_std: float):
    """Equation (2) (or MCP) with each dim's precisions scaled by the largest of them, in log
    space, so that stds and weights anywhere in the floats compose without overflow or
    underflow: precision_k = w_k / s_k^2 = exp(l_k), l_k - max_j l in [-inf, 0]. `w` normalised."""
    owner, scatter, coverage, _ = _structure(action_indices, action_dim)
    with np.errstate(divide="ignore"):  # log 0 = -inf: a primitive without weight
        log_w = np.log(w)
    terms = np.where(scatter > 0, (log_w[..., owner] - 2.0 * np.log(s))[..., :, None], -np.inf)
    means = np.broadcast_to(mu[..., :, None], terms.shape)
    if rule == "mcp":  # the padding of every primitive that does not cover a dim
        pad = np.where(coverage > 0, -np.inf, (log_w - 2.0 * math.log(pad_std))[..., :, None])
        terms = np.concatenate([terms, pad], -2)
        means = np.concatenate([means, np.zeros(pad.shape)], -2)
    top = terms.max(-2)  # (..., D): -inf where no primitive with weight covers the dim
    weighted = np.isfinite(top)
    top = np.where(weighted, top, 0.0)
    scaled = np.exp(terms - top[..., None, :])
    denom = scaled.sum(-2)
    safe = np.where(weighted, denom, 1.0)
    mean = ((scaled / safe[..., None, :]) * means).sum(-2)  # a convex combination: no overflow
    spread = np.exp(-0.5 * top)  # 1 / sqrt(the largest precision)
    if rule == "mcp":
        return mean, spread / np.sqrt(safe)
    covered_weight = w @ coverage
    mean = np.where(weighted, covered_weight * mean, 0.0)
    std = np.where(weighted, np.sqrt(covered_weight / safe) * spread, 1.0)
    return mean, std


def _check_shapes(means, stds, weights, sizes):
    """The common batch size (None when unbatched); ValueError on any shape mismatch."""
    batch_shapes = set()
    for i, (m, s, k) in enumerate(zip(means, stds, sizes)):
        if tuple(m.shape) != tuple(s.shape):
            raise ValueError(f"means[{i}] has shape {tuple(m.shape)} but stds[{i}] has shape {tuple(s.shape)}")
        if m.ndim not in (1, 2) or m.shape[-1] != k:
            raise ValueError(
                f"means[{i}] has shape {tuple(m.shape)}; expected ({k},) or (B, {k}) for its {k} action indices"
            )
        batch_shapes.add(tuple(m.shape[:-1]))
    if len(batch_shapes) != 1:
        raise ValueError(f"primitives disagree on the batch shape: {sorted(batch_shapes)}")
    (batch_shape,) = batch_shapes
    num = len(sizes)
    if weights.ndim not in (1, 2) or weights.shape[-1] != num:
        raise ValueError(f"weights have shape {tuple(weights.shape)}; expected ({num},) or (B, {num})")
    if weights.ndim == 2 and (tuple(weights.shape[:-1]) != batch_shape):
        raise ValueError(
            f"weights have shape {tuple(weights.shape)} but the means' batch shape is {batch_shape or 'unbatched'}"
        )
    return batch_shape[0] if batch_shape else None


def _check_values(means_finite: bool, stds_ok: bool, weights_ok: bool, sums_positive: bool) -> None:
    if not means_finite:
        raise ValueError("means contain NaN or infinite values")
    if not stds_ok:
        raise ValueError("stds must be finite and > 0 (got a value <= 0, NaN or infinite)")
    if not weights_ok:
        raise ValueError("weights must be finite and >= 0 (got a negative, NaN or infinite weight)")
    if not sums_positive:
        raise ValueError("weights are all zero (in at least one batch row): nothing to normalise")


def _compose_torch(means, stds, weights, key, action_dim, sizes, rule, pad_std):
    ref = next(x for x in (*means, *stds, weights) if _is_torch(x))
    dtype = ref.dtype if ref.dtype.is_floating_point else torch.get_default_dtype()
    device = ref.device

    def as_tensor(x):
        if _is_torch(x) and x.dtype == dtype and x.device == device:
            return x
        return torch.as_tensor(x, dtype=dtype, device=device)

    means = [as_tensor(m) for m in means]
    stds = [as_tensor(s) for s in stds]
    weights = as_tensor(weights)
    _check_shapes(means, stds, weights, sizes)
    owner, scatter, coverage = _torch_structure(key, action_dim, dtype, device)
    mu = torch.cat(means, -1) if len(means) > 1 else means[0]
    s = torch.cat(stds, -1) if len(stds) > 1 else stds[0]
    weight_sums = weights.sum(-1, keepdim=True)
    w = weights / weight_sums
    with torch.no_grad():  # all value checks in one synchronisation (min/max propagate NaN)
        mu_lo, mu_hi = torch.aminmax(mu)
        s_lo, s_hi = torch.aminmax(s)
        w_lo, w_hi = torch.aminmax(weights)
        w_positive = torch.where(w > 0, w, torch.ones_like(w)).min()  # the smallest w_i > 0
        stats = torch.stack([mu_lo, mu_hi, s_lo, s_hi, w_lo, w_hi, weight_sums.min(), weight_sums.max(),
                             w_positive]).tolist()
    _check_values(
        -math.inf < stats[0] and stats[1] < math.inf,
        stats[2] > 0 and stats[3] < math.inf,
        stats[4] >= 0 and stats[5] < math.inf,
        stats[6] > 0,
    )
    if not _torch_in_range(stats, dtype, len(owner) + len(sizes), pad_std if rule == "mcp" else None):
        if not math.isfinite(stats[7]):
            w = weights / weights.amax(-1, keepdim=True)
            w = w / w.sum(-1, keepdim=True)
        return _compose_torch_in_log_space(mu, s, w, owner, scatter, coverage, rule, pad_std)
    if rule == "binary":
        # one-hot; `0 * w` keeps the weights in the graph so their gradient is 0, not None
        w = torch.zeros_like(w).scatter_(-1, w.argmax(-1, keepdim=True), 1.0) + 0.0 * w
    precision = w.index_select(-1, owner) / (s * s)
    numer, denom = (precision * mu) @ scatter, precision @ scatter
    if _covers_everything(key, action_dim):  # W_j = 1 and no padding: the fast path, any rule
        return numer / denom, denom.rsqrt()
    if rule == "mcp":
        denom = denom + (w @ (1.0 - coverage)) / (pad_std * pad_std)
        return numer / denom, denom.rsqrt()
    covered_weight = w @ coverage
    if rule == "hpc" and stats[4] > 0:  # every weight > 0, so every W_j > 0
        return covered_weight * numer / denom, (covered_weight / denom).sqrt()
    # W_j = 0 (no weight on any primitive covering j): denom = numer = W_j = 0 there; adding 1
    # to the denominator gives mean 0, and adding 1 to the variance gives std 1 (module doc).
    # `empty` is a constant, so gradients stay finite.
    empty = (denom <= 0).to(dtype)
    safe = denom + empty
    return covered_weight * numer / safe, (covered_weight / safe + empty).sqrt()


def _torch_in_range(stats, dtype, terms: int, pad_std: float | None) -> bool:
    """Whether equation (2)'s direct arithmetic stays inside `dtype` for inputs with these
    ranges (the torch path decides from the checked statistics, without a second
    synchronisation): every precision w_i / s^2 normal, and no sum of up to `terms` of them,
    times a mean, overflowing. A margin of 1e3 either way covers the sums."""
    info = torch.finfo(dtype)
    largest_std = max(stats[3], pad_std or 0.0)
    largest_variance = largest_std * largest_std
    smallest_precision = stats[8] / largest_variance if largest_variance > 0 else math.inf
    smallest_variance = stats[2] * stats[2]
    largest_precision = 1.0 / smallest_variance if smallest_variance > 0 else math.inf
    largest_mean = max(abs(stats[0]), abs(stats[1]), 1.0)
    return (math.isfinite(stats[7]) and smallest_precision > 1e3 * info.tiny
            and terms * largest_precision * largest_mean < info.max / 1e3)


def _compose_torch_in_log_space(mu, s, w, owner, scatter, coverage, rule: str, pad_std: float):
    """_compose_in_log_space in torch (differentiable: a weight of 0 is log 0 = -inf through a
    `where`, so no gradient is inf x 0)."""
    if rule == "binary":
        w = torch.zeros_like(w).scatter_(-1, w.argmax(-1, keepdim=True), 1.0) + 0.0 * w
    minus_inf = torch.tensor(-math.inf, dtype=w.dtype, device=w.device)
    # log of the weight itself, subnormal ones too (clamping them to the smallest normal made a
    # dim covered by a weight of 3e-42 alone compose with 1/60 of its primitive's std)
    log_w = torch.where(w > 0, torch.where(w > 0, w, torch.ones_like(w)).log(), minus_inf)
    covers = scatter > 0
    terms = torch.where(covers, (log_w.index_select(-1, owner) - 2.0 * s.log()).unsqueeze(-1), minus_inf)
    means = mu.unsqueeze(-1).expand(terms.shape)
    if rule == "mcp":
        pad = torch.where(coverage > 0, minus_inf, (log_w - 2.0 * math.log(pad_std)).unsqueeze(-1))
        terms = torch.cat([terms, pad], -2)
        means = torch.cat([means, torch.zeros_like(pad)], -2)
    top = terms.amax(-2)
    weighted = torch.isfinite(top)
    top = torch.where(weighted, top, torch.zeros_like(top))
    scaled = (terms - top.unsqueeze(-2)).exp()
    denom = scaled.sum(-2)
    safe = torch.where(weighted, denom, torch.ones_like(denom))
    mean = ((scaled / safe.unsqueeze(-2)) * means).sum(-2)
    spread = (-0.5 * top).exp()
    if rule == "mcp":
        return mean, spread / safe.sqrt()
    covered_weight = w @ coverage
    mean = torch.where(weighted, covered_weight * mean, torch.zeros_like(mean))
    # the square root of 1 where no weight covers the dim, not of 0: `where` passes a zero
    # gradient to the branch it drops, and sqrt's backward at 0 turns that zero into 0/0 = NaN
    ratio = torch.where(weighted, covered_weight / safe, torch.ones_like(covered_weight))
    std = torch.where(weighted, ratio.sqrt() * spread, torch.ones_like(mean))
    return mean, std
