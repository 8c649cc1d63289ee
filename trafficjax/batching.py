"""Batch axes kept last: the helpers every batch-last module shares.

A batch-last rollout keeps the episodes on the trailing axes of every per-cell array
(``vehicles`` (C, *B)), where per-cell work vectorises over episodes. Parameters are (C,)- or
(N, K)-led, so they need unit axes appended to broadcast; functions of one episode are vmapped
over each trailing axis. Sums over the leading class axis of multi-class arrays are here too.
"""

from __future__ import annotations

import functools
import operator

import jax
import jax.numpy as jnp
import numpy as np


def trailing(x, n: int):
    """``x`` with ``n`` unit axes appended, so (C,)-led parameters broadcast against (C, *B)
    arrays. Static numpy arrays stay numpy, so they reach XLA as constants."""
    reshape = np.reshape if isinstance(x, np.ndarray) else jnp.reshape
    return reshape(x, np.shape(x) + (1,) * n)


def add_all(xs):
    """x_0 + x_1 + … of a sequence of arrays, left to right: XLA fuses the adds into the
    neighbouring elementwise work, where a reduction over a class axis is a kernel of its own on
    CPUs (an XNNPACK fusion), which measured slower (docs/multiclass.md, "Cost")."""
    return functools.reduce(operator.add, xs)


def class_sum(x):
    """Σ_u x[u] over the leading (class) axis of a (K, …) array as ``add_all`` of its slices; the
    one class itself when K = 1."""
    return add_all([x[u] for u in range(x.shape[0])])


def columns(like):
    """``col(x)``: ``trailing(x, n)`` with n the batch axes of ``like`` (a (C, *B) array)."""
    n = jnp.ndim(like) - 1
    return lambda x: trailing(x, n)


def over_trailing(fn, batch: tuple[int, ...], in_axes, out_axes=-1):
    """``fn`` vmapped over each trailing batch axis (itself for an unbatched episode)."""
    for _ in batch:
        fn = jax.vmap(fn, in_axes=in_axes, out_axes=out_axes)
    return fn


def broadcast(tree, batch: tuple[int, ...]):
    """Every leaf of ``tree`` repeated over trailing ``batch`` axes (an initial state for a batch)."""
    return jax.tree.map(lambda x: jnp.broadcast_to(trailing(x, len(batch)), jnp.shape(x) + batch), tree)
