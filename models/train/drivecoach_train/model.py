"""The paper's CNN (seed paper II.C) in plain JAX.

input [N,1,5,7] (NCHW) -> Conv2x2(32) ELU -> Conv2x2(64) ELU -> Conv2x2(128) ELU
(VALID, stride 1: 5x7 -> 4x6 -> 3x5 -> 2x4) -> flatten (C,H,W order, = ONNX Flatten)
-> Dense(w1) ELU -> Dense(w2) ELU -> Dense(1) linear.

Parameters are stored in ONNX layouts so export is a copy: conv W [O,I,2,2] (OIHW),
conv b [O]; dense W [in,out] (Gemm B), dense b [out].
"""

from __future__ import annotations

from typing import Dict, List, Sequence

import jax
import jax.numpy as jnp
import numpy as np

CONV_CHANNELS = (32, 64, 128)
KERNEL = 2
IN_H, IN_W = 5, 7
DEFAULT_DENSE = (64, 32)

Params = Dict[str, List[Dict[str, jnp.ndarray]]]


def flat_dim() -> int:
    h, w = IN_H - len(CONV_CHANNELS) * (KERNEL - 1), IN_W - len(CONV_CHANNELS) * (KERNEL - 1)
    return CONV_CHANNELS[-1] * h * w


def _glorot(key, shape, fan_in, fan_out):
    lim = np.sqrt(6.0 / (fan_in + fan_out))
    return jax.random.uniform(key, shape, jnp.float32, -lim, lim)


def init_params(key, dense: Sequence[int] = DEFAULT_DENSE) -> Params:
    """Glorot-uniform weights, zero biases (the Keras defaults the paper most likely used)."""
    keys = jax.random.split(key, len(CONV_CHANNELS) + len(dense) + 1)
    conv = []
    c_in = 1
    for i, c_out in enumerate(CONV_CHANNELS):
        rf = KERNEL * KERNEL
        conv.append(
            {
                "w": _glorot(keys[i], (c_out, c_in, KERNEL, KERNEL), c_in * rf, c_out * rf),
                "b": jnp.zeros((c_out,), jnp.float32),
            }
        )
        c_in = c_out
    dense_p = []
    d_in = flat_dim()
    for j, d_out in enumerate(list(dense) + [1]):
        dense_p.append(
            {
                "w": _glorot(keys[len(CONV_CHANNELS) + j], (d_in, d_out), d_in, d_out),
                "b": jnp.zeros((d_out,), jnp.float32),
            }
        )
        d_in = d_out
    return {"conv": conv, "dense": dense_p}


def param_count(params: Params) -> int:
    return int(sum(np.prod(x.shape) for x in jax.tree_util.tree_leaves(params)))


def dense_widths(params: Params) -> List[int]:
    """Hidden dense widths (the 1-unit output layer is implied)."""
    return [int(l["b"].shape[0]) for l in params["dense"][:-1]]


def _conv2x2_nhwc(x, w):
    """2x2 VALID stride-1 conv on NHWC activations with OIHW weights, as im2col + one GEMM.

    For these tiny shapes this is several times faster on CPU than lax.conv; it is the
    same math as ONNX Conv (cross-correlation), checked against lax.conv in the tests.
    """
    h, wd = x.shape[1] - 1, x.shape[2] - 1
    patches = jnp.concatenate(
        [x[:, 0:h, 0:wd, :], x[:, 0:h, 1 : wd + 1, :], x[:, 1 : h + 1, 0:wd, :], x[:, 1 : h + 1, 1 : wd + 1, :]],
        axis=-1,
    )  # [N,h,w,4C], patch order (kh, kw, c)
    wk = jnp.transpose(w, (2, 3, 1, 0)).reshape(4 * w.shape[1], w.shape[0])  # [(kh,kw,c), O]
    n = x.shape[0]
    return jnp.dot(patches.reshape(n * h * wd, -1), wk).reshape(n, h, wd, w.shape[0])


def apply_normalized(params: Params, xn: jnp.ndarray, conv_impl: str = "im2col") -> jnp.ndarray:
    """Normalised [N,1,5,7] (NCHW) -> normalised prediction [N,1]."""
    if conv_impl == "im2col":
        x = jnp.transpose(xn, (0, 2, 3, 1))  # NHWC
        for layer in params["conv"]:
            x = jax.nn.elu(_conv2x2_nhwc(x, layer["w"]) + layer["b"])
        x = jnp.transpose(x, (0, 3, 1, 2))  # back to NCHW so the flatten order is ONNX's (C,H,W)
    elif conv_impl == "lax":
        x = xn
        for layer in params["conv"]:
            y = jax.lax.conv_general_dilated(x, layer["w"], (1, 1), "VALID", dimension_numbers=("NCHW", "OIHW", "NCHW"))
            x = jax.nn.elu(y + layer["b"][None, :, None, None])
    else:
        raise ValueError(conv_impl)
    x = x.reshape(x.shape[0], -1)
    n = len(params["dense"])
    for i, layer in enumerate(params["dense"]):
        x = jnp.dot(x, layer["w"]) + layer["b"]
        if i < n - 1:
            x = jax.nn.elu(x)
    return x


def apply_raw(params: Params, norm_consts: Dict[str, jnp.ndarray], x_raw: jnp.ndarray, conv_impl: str = "im2col"):
    """Raw [N,1,5,7] -> steering-wheel angle [N,1] in rad; the same computation as the ONNX graph.

    norm_consts: in_mean [1,1,5,7], in_std [1,1,5,7], out_mean [1], out_std [1] (float32).
    """
    xn = (x_raw - norm_consts["in_mean"]) / norm_consts["in_std"]
    yn = apply_normalized(params, xn, conv_impl)
    return yn * norm_consts["out_std"] + norm_consts["out_mean"]


def norm_consts(norm, permutations) -> Dict[str, jnp.ndarray]:
    m, s = norm.matrices(permutations)
    return {
        "in_mean": jnp.asarray(m, jnp.float32),
        "in_std": jnp.asarray(s, jnp.float32),
        "out_mean": jnp.asarray([norm.target_mean], jnp.float32),
        "out_std": jnp.asarray([norm.target_std], jnp.float32),
    }


def to_numpy(params: Params) -> Params:
    return jax.tree_util.tree_map(lambda a: np.asarray(a, np.float32), params)
