"""Numba-compiled forward pass of :class:`~cmpbench.planners.cntfields.model.TimeField` for
planning on the CPU.

The planning loop evaluates the field once per step, usually for one query (``N = 1``). There
the torch forward pass is hundreds of tiny tensor ops on 64-wide layers, and their per-op
overhead (not the arithmetic) was most of each step. These kernels compute what
``TimeField.both_endpoints`` computes — the speed and ``∇T`` at both endpoints (not ``τ``) —
in scalar compiled code, in float64 from the model's float32 weights: 0.1 ms instead of 1.2 ms
per single-query call, 3-4x faster single-query planning on geometric-v1 and door-v1
(``benchmarks/cntfields_field_speed.py``). The torch code stays the reference (training
back-propagates through it, GPUs run it), and ``tests/test_cntfields_compiled_field.py``
checks that both agree.

The layout follows the model: every layer works on one array ``[m + 2, H]`` per configuration
(row 0 value, rows ``1..m`` Jacobian, row ``m + 1`` Laplacian). Weights are passed transposed
(``[in, out]``, so that the innermost loop runs over contiguous outputs) and the residual
blocks' layers stacked (``[2 · blocks, H, H]``, ``fc1`` then ``fc2`` of each block).
``cache=True`` keeps the machine code in ``__pycache__``, so a new process loads it (0.4 s)
instead of compiling (4 s, once per machine); :func:`compiled_field` does that load or compile
before returning, outside any timed solve.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from cmpbench.planners.cntfields.model import TimeField

_SOFTPLUS_THRESHOLD = 20.0   # torch's softplus returns its input where β z exceeds this


def compiled_field(model: TimeField):
    """The planning loop's ``field(q0, qT) -> (S(q0), S(qT), ∇_{q0}T, ∇_{qT}T)`` on the model's
    weights as they are now (copied to float64 once; later changes to the model are not seen)."""
    def array(t):
        return np.ascontiguousarray(t.detach().cpu().double().numpy())

    def layers(linears, width):
        if not linears:
            return np.zeros((0, width, width)), np.zeros((0, width))
        return np.stack([array(l.weight.T) for l in linears]), np.stack([array(l.bias) for l in linears])

    enc = [l for b in model.enc_blocks for l in (b.fc1, b.fc2)]
    head = [l for b in model.head_blocks for l in (b.fc1, b.fc2)]
    weights = (array(model.center), float(model.scale), 2 * math.pi * array(model.fourier),
               array(model.enc_in.weight.T), array(model.enc_in.bias), *layers(enc, model.enc_in.out_features),
               array(model.head_in.weight.T), array(model.head_in.bias), *layers(head, model.head_in.out_features),
               array(model.head_out.weight[0]), float(model.head_out.bias.detach()[0]),
               float(model.beta), float(model.k), float(model.eta))

    def field(q0: np.ndarray, qT: np.ndarray):
        q0, qT = np.ascontiguousarray(q0, dtype=np.float64), np.ascontiguousarray(qT, dtype=np.float64)
        n, m = q0.shape
        out = np.empty(n), np.empty(n), np.empty((n, m)), np.empty((n, m))
        _both_endpoints(q0, qT, *weights, *out)
        return out

    field(np.zeros((1, model.dim)), np.ones((1, model.dim)))   # load or compile the kernels now
    return field


@numba.njit(cache=True)
def _both_endpoints(q0, qT, center, scale, w_fourier, enc_w, enc_b, enc_blocks_w, enc_blocks_b,
                    head_w, head_b, head_blocks_w, head_blocks_b, out_w, out_b, beta, k, eta,
                    s0, s_t, g0, g_t):
    """``TimeField.both_endpoints`` for every row of ``q0``/``qT`` into ``s0, s_t [N]`` and
    ``g0, g_t [N, m]``: each endpoint encoded once, the head run for ``q0 → qT`` and ``qT → q0``."""
    m, rows = q0.shape[1], q0.shape[1] + 2
    width, head_width = enc_w.shape[1], head_w.shape[1]
    x0, x_t, diff = np.empty(m), np.empty(m), np.empty(m)
    feat = np.empty((rows, enc_w.shape[0]))
    e0, e_t, t1, t2 = np.empty((rows, width)), np.empty((rows, width)), np.empty((rows, width)), np.empty((rows, width))
    sym = np.empty((rows, head_w.shape[0]))
    h, u1, u2 = np.empty((rows, head_width)), np.empty((rows, head_width)), np.empty((rows, head_width))
    for i in range(q0.shape[0]):
        for d in range(m):
            x0[d] = (q0[i, d] - center[d]) / scale
            x_t[d] = (qT[i, d] - center[d]) / scale
            diff[d] = x0[d] - x_t[d]
        _encode(x0, w_fourier, enc_w, enc_b, enc_blocks_w, enc_blocks_b, beta, feat, t1, t2, e0)
        _encode(x_t, w_fourier, enc_w, enc_b, enc_blocks_w, enc_blocks_b, beta, feat, t1, t2, e_t)
        s0[i] = _head_speed(e_t[0], e0, diff, head_w, head_b, head_blocks_w, head_blocks_b, out_w, out_b,
                            beta, k, eta, sym, h, u1, u2, g0[i])
        for d in range(m):
            diff[d] = -diff[d]
        s_t[i] = _head_speed(e0[0], e_t, diff, head_w, head_b, head_blocks_w, head_blocks_b, out_w, out_b,
                             beta, k, eta, sym, h, u1, u2, g_t[i])


@numba.njit(cache=True)
def _encode(x, w_fourier, enc_w, enc_b, blocks_w, blocks_b, beta, feat, t1, t2, out):
    """``TimeField._encode`` of one normalised configuration into ``out [m + 2, W]``: Fourier
    features (into ``feat``), input layer, residual blocks (``t1``, ``t2``: scratch)."""
    m, n_f = w_fourier.shape
    for f in range(n_f):
        phase, wsq = 0.0, 0.0
        for d in range(m):
            phase += x[d] * w_fourier[d, f]
            wsq += w_fourier[d, f] * w_fourier[d, f]
        c, s = math.cos(phase), math.sin(phase)
        feat[0, f], feat[0, n_f + f] = c, s
        for d in range(m):
            feat[1 + d, f], feat[1 + d, n_f + f] = -s * w_fourier[d, f], c * w_fourier[d, f]
        feat[m + 1, f], feat[m + 1, n_f + f] = -c * wsq, -s * wsq
    _linear(feat, enc_w, enc_b, out)
    _softplus(out, beta)
    _blocks(out, blocks_w, blocks_b, beta, t1, t2)


@numba.njit(cache=True)
def _head_speed(a, b, diff, head_w, head_b, blocks_w, blocks_b, out_w, out_b, beta, k, eta, sym, h, t1, t2,
                grad_t):
    """``TimeField._head`` on ``(a, b)`` (``a`` the other endpoint's encoded value, ``b`` the
    moving endpoint's encoding), then ``TimeField._speed``: returns ``S`` and writes ``∇T`` into
    ``grad_t``; ``diff`` is the moving endpoint minus the other (``sym``, ``h``, ``t1``, ``t2``:
    scratch)."""
    rows, width = b.shape
    m = rows - 2
    for j in range(width):   # TimeField._symmetric: [smax | smin] of the two encodings
        bv, jj = b[0, j], 0.0
        for d in range(1, m + 1):
            jj += b[d, j] * b[d, j]
        e = math.exp(-k * abs(bv - a[j]))   # one exponential for smax, smin and p = ∂smax/∂b
        p = 1.0 / (1.0 + e) if bv >= a[j] else e / (1.0 + e)
        curv = k * p * (1.0 - p) * jj
        soft = math.log1p(e) / k            # logaddexp(k a, k b) / k = max(a, b) + soft
        sym[0, j], sym[0, width + j] = max(a[j], bv) + soft, min(a[j], bv) - soft
        for d in range(1, m + 1):
            sym[d, j], sym[d, width + j] = p * b[d, j], (1.0 - p) * b[d, j]
        sym[m + 1, j], sym[m + 1, width + j] = curv + p * b[m + 1, j], (1.0 - p) * b[m + 1, j] - curv
    _linear(sym, head_w, head_b, h)
    _softplus(h, beta)
    _blocks(h, blocks_w, blocks_b, beta, t1, t2)
    y = np.zeros(rows)   # head_out, then τ = sigmoid(0.1 y) with its gradient g and Laplacian
    for r in range(rows):
        for j in range(h.shape[1]):
            y[r] += h[r, j] * out_w[j]
    tau = _sigmoid(0.1 * (y[0] + out_b))
    d1 = 0.1 * tau * (1.0 - tau)
    d2 = 0.1 * d1 * (1.0 - 2.0 * tau)
    r2, yy, dot, gg = 0.0, 0.0, 0.0, 0.0
    for d in range(m):
        g = d1 * y[1 + d]
        r2 += diff[d] * diff[d]
        yy += y[1 + d] * y[1 + d]
        dot += diff[d] * g
        gg += g * g
    lap = d2 * yy + d1 * y[m + 1]
    r = math.sqrt(r2)
    for d in range(m):
        grad_t[d] = diff[d] / max(r * tau, 1e-12) - r / (tau * tau) * d1 * y[1 + d]
    sq = (tau * tau - 2.0 * tau * dot + r2 * gg) / tau ** 4
    return 1.0 / max(math.sqrt(max(sq, 1e-12)) + eta * lap, 1e-2)


@numba.njit(cache=True)
def _blocks(h, blocks_w, blocks_b, beta, t1, t2):
    """The ``_ResBlock`` s in order, in place on ``h [m + 2, H]``: ``h ← σ(h + W2 σ(W1 h))``
    (``t1``, ``t2``: scratch of ``h``'s shape)."""
    rows, width = h.shape
    for blk in range(blocks_w.shape[0] // 2):
        _linear(h, blocks_w[2 * blk], blocks_b[2 * blk], t1)
        _softplus(t1, beta)
        _linear(t1, blocks_w[2 * blk + 1], blocks_b[2 * blk + 1], t2)
        for r in range(rows):
            for j in range(width):
                h[r, j] += t2[r, j]
        _softplus(h, beta)


@numba.njit(cache=True)
def _linear(x, w, bias, out):
    """Forward-mode linear layer ``out = x W`` (``w`` is ``[in, out]``); the bias only shifts the
    value row."""
    rows, n_in = x.shape
    n_out = w.shape[1]
    for r in range(rows):
        for j in range(n_out):
            out[r, j] = bias[j] if r == 0 else 0.0
        for i in range(n_in):
            xi = x[r, i]
            for j in range(n_out):
                out[r, j] += xi * w[i, j]


@numba.njit(cache=True)
def _softplus(x, beta):
    """Forward-mode ``softplus_β`` in place: ``J' = σ' J``, ``Δ' = σ'' ‖J‖² + σ' Δ``."""
    rows, width = x.shape
    for j in range(width):
        z = x[0, j]
        e = math.exp(-beta * abs(z))        # one exponential for σ' = sigmoid(β z) and the value
        s = 1.0 / (1.0 + e) if z >= 0.0 else e / (1.0 + e)
        jj = 0.0
        for d in range(1, rows - 1):
            jj += x[d, j] * x[d, j]
            x[d, j] *= s
        x[rows - 1, j] = beta * s * (1.0 - s) * jj + s * x[rows - 1, j]
        x[0, j] = z if beta * z > _SOFTPLUS_THRESHOLD else max(z, 0.0) + math.log1p(e) / beta


@numba.njit(cache=True)
def _sigmoid(z):
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)
