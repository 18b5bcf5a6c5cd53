"""A compiled dense forward of the assignment logits, for inference on one state (beyond the paper: speed).

:class:`DenseAssign` holds a frozen copy of a policy's encoder and assignment-head weights and computes the
assignment logits ``[M, N]`` of one observation straight from the env's numpy arrays: the pair features of
:func:`dualgraph.nn.policy.obs_to_batch`, the node encoders, R rounds of UAV edge attention (eq.
eqUavAttentionScore .. eqUavEmbeddingUpdate) and task DAG messages (eq. eqTaskDirectedMessage,
eqTaskEmbeddingUpdate), L all-node layers (eq. eqAllNodeAttention, eqAllNodeFfn), the pooled graph
embedding and the assignment head (eq. eqAssignmentProb). Each block is a small numba function over dense
arrays (no torch call, no tensor conversion); the matrix products are plain loops (:func:`_affine`), which
on these small matrices beat a BLAS call. The blocks compute in float32 (default, the torch policy's own
precision) or float64 (``dtype``); the pair features and the returned logits are float64 either way.
Measured by ``scripts/bench_dense.py`` (the shipped checkpoint, one core): at 5 x 6 about 0.4 ms in
float32, 0.83-0.84x the float64 kernel and 0.2x the observation's tensors plus a traced torch forward; at
20 x 50 about 3.5 ms, about the traced forward's time (there the attention's work dominates).

The torch modules stay the reference (training, batches, gradients, the other heads); this path is for the
searches that need only the assignment prior (:func:`dualgraph.nn.search.policy_prior` and
:func:`~dualgraph.nn.search.learned_search` with ``dense=True``). Both dtypes agree with the eager policy to
float32 rounding (tested on random states, every encoder kind; a LayerNorm eps other than torch's default
is refused) and give the learned search the same decisions (tested). Like the traced path, it holds the
weights the policy had when it was built.
"""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from dualgraph.env.observation import (
    CYCLES_SCALE,
    DATA_SCALE,
    FREQ_SCALE,
    POS_SCALE,
    RATE_SCALE,
    SENSE_SCALE,
    TIME_SCALE,
    VEL_SCALE,
    TaskFeature,
    UavFeature,
)
from dualgraph.nn.layers import NEG  # the masked logit

if TYPE_CHECKING:
    from dualgraph.nn.policy import DualGraphPolicy

LN_EPS = 1e-5  # the eps of every LayerNorm of the policy (torch's default; checked when a kernel is built)


@njit(cache=True)
def _ln(x, g, b):  # pragma: no cover - compiled
    """LayerNorm over the last axis (biased variance, eps 1e-5, as torch)."""
    r, d = x.shape
    out = np.empty_like(x)
    for i in range(r):
        mu = 0.0
        for c in range(d):
            mu += x[i, c]
        mu /= d
        var = 0.0
        for c in range(d):
            var += (x[i, c] - mu) ** 2
        inv = 1.0 / math.sqrt(var / d + LN_EPS)
        for c in range(d):
            out[i, c] = (x[i, c] - mu) * inv * g[c] + b[c]
    return out


@njit(cache=True)
def _affine(x, w, b, relu):  # pragma: no cover - compiled
    """``x @ w + b`` (weights ``[in, out]``), then ReLU if ``relu``; in ``x``'s dtype. A plain loop (the
    output row innermost, which the compiler vectorises): on the policy's small matrices it is faster than
    a BLAS call, in float32 about 1.5-2x."""
    r, k = x.shape
    c = w.shape[1]
    out = np.empty((r, c), x.dtype)
    for i in range(r):
        for j in range(c):
            out[i, j] = b[j]
        for q in range(k):
            xv = x[i, q]
            for j in range(c):
                out[i, j] += xv * w[q, j]
    if relu:
        _relu_(out)
    return out


@njit(cache=True)
def _relu_(x):  # pragma: no cover - compiled
    """ReLU of a 2-D array in place."""
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            if x[i, j] < 0:
                x[i, j] = 0


@njit(cache=True)
def _mm(x, w):  # pragma: no cover - compiled
    """``x @ w`` in ``x``'s dtype (:func:`_affine` with a zero bias)."""
    return _affine(x, w, np.zeros(w.shape[1], x.dtype), False)


@njit(cache=True)
def _mlp2(x, w1, b1, w2, b2):  # pragma: no cover - compiled
    """Linear, ReLU, Linear (weights ``[in, out]``)."""
    return _affine(_affine(x, w1, b1, True), w2, b2, False)


@njit(cache=True)
def _uav_round(h, adj, e, wq, wk, we, a, wu, w0, b0, g, b, heads, attention):  # pragma: no cover
    """One round of edge-aware UAV attention (:class:`~dualgraph.nn.layers.UavEdgeAttention`):
    eq. eqUavAttentionScore, eqUavAttentionCoefficient, eqUavEmbeddingUpdate. ``adj`` ``[N, N]`` bool,
    ``e`` ``[N, N, E]``; ``attention`` False: equal weights ``1/|N_i|``."""
    n, d = h.shape
    dh = d // heads
    q, k, v = _mm(h, wq), _mm(h, wk), _mm(h, wu)
    ew = _mm(e.reshape(n * n, e.shape[2]), we)  # [N N, D]
    mu = np.zeros((n, d), h.dtype)
    s = np.empty(n)
    for i in range(n):
        cnt = 0
        for j in range(n):
            cnt += adj[i, j]
        if cnt == 0:
            continue
        for hh in range(heads):
            lo = hh * dh
            if attention:
                mx = -np.inf
                for j in range(n):
                    if adj[i, j]:
                        acc = 0.0
                        for c in range(lo, lo + dh):
                            z = q[i, c] + k[j, c] + ew[i * n + j, c]
                            acc += (z if z > 0.0 else 0.2 * z) * a[hh, c - lo]
                        s[j] = acc
                        mx = max(mx, acc)
                tot = 0.0
                for j in range(n):
                    if adj[i, j]:
                        s[j] = math.exp(s[j] - mx)
                        tot += s[j]
            else:
                tot = float(cnt)
                for j in range(n):
                    s[j] = 1.0
            for j in range(n):
                if adj[i, j]:
                    w = s[j] / tot
                    for c in range(lo, lo + dh):
                        mu[i, c] += w * v[j, c]
    upd = _affine(h, w0, b0, False) + mu
    _relu_(upd)
    return _ln(h + upd, g, b)


@njit(cache=True)
def _task_round(h, adj, wp, ws, p1, p1b, p2, p2b, g, b, eps):  # pragma: no cover - compiled
    """One round of DAG messages (:class:`~dualgraph.nn.layers.TaskDagMessage`): eq.
    eqTaskDirectedMessage, eqTaskEmbeddingUpdate. ``adj[p, m]``: p precedes m."""
    m, d = h.shape
    hp, hs = _mm(h, wp), _mm(h, ws)
    x = np.zeros((m, 3 * d), h.dtype)
    for r in range(m):
        npred, nsucc = 0.0, 0.0
        for c in range(m):
            if adj[c, r]:  # c precedes r
                npred += 1.0
                for k in range(d):
                    x[r, d + k] += hp[c, k]
            if adj[r, c]:  # c succeeds r
                nsucc += 1.0
                for k in range(d):
                    x[r, 2 * d + k] += hs[c, k]
        for k in range(d):
            x[r, k] = h[r, k]
            x[r, d + k] /= npred + eps
            x[r, 2 * d + k] /= nsucc + eps
    return _ln(h + _mlp2(x, p1, p1b, p2, p2b), g, b)


@njit(cache=True)
def _all_node(z, mask, n1g, n1b, inw, inb, ow, ob, n2g, n2b, f1, f1b, f2, f2b, nh, att):  # pragma: no cover
    """One all-node layer (:class:`~dualgraph.nn.layers.AllNodeLayer`): eq. eqAllNodeAttention,
    eqAllNodeFfn (pre-norm). ``att`` True: multi-head attention over the valid nodes (``inw``
    ``[D, 3D]`` the q, k, v projections, ``ow`` the output one); False: the mean of the valid nodes
    through ``inw`` ``[D, D]`` (the ablation's ``mix``)."""
    t, d = z.shape
    y = _ln(z, n1g, n1b)
    if att:
        dh = d // nh
        scale = 1.0 / math.sqrt(dh)
        qkv = _affine(y, inw, inb, False)
        kt = np.ascontiguousarray(qkv[:, d : 2 * d].T)  # [D, T]: the score loop runs along the nodes
        o = np.zeros((t, d), z.dtype)
        s = np.empty(t, z.dtype)
        for r in range(t):
            for hh in range(nh):
                lo = hh * dh
                s[:] = 0
                for c in range(lo, lo + dh):
                    qv = qkv[r, c]
                    for u in range(t):
                        s[u] += qv * kt[c, u]
                mx = -np.inf
                for u in range(t):
                    if mask[u]:
                        mx = max(mx, s[u] * scale)
                tot = 0.0
                for u in range(t):
                    if mask[u]:
                        s[u] = math.exp(s[u] * scale - mx)
                        tot += s[u]
                for u in range(t):
                    if mask[u]:
                        w = s[u] / tot
                        for c in range(lo, lo + dh):
                            o[r, c] += w * qkv[u, 2 * d + c]
        a = _affine(o, ow, ob, False)
    else:
        mean = np.zeros((1, d), z.dtype)
        cnt = 0
        for u in range(t):
            if mask[u]:
                mean[0] += y[u]
                cnt += 1
        mean /= max(cnt, 1)
        a = np.zeros((t, d), z.dtype) + _affine(mean, inw, inb, False)
    z = z + a
    z = z + _mlp2(_ln(z, n2g, n2b), f1, f1b, f2, f2b)
    for r in range(t):
        if not mask[r]:
            z[r] = 0.0
    return z


@njit(cache=True, error_model="numpy")
def _pair_features(tf, uf, link, cand_in, uav_mask, cols, scales):  # pragma: no cover - compiled
    """The 7 task-UAV pair features of :func:`dualgraph.nn.policy.obs_to_batch` ``[M, N, 7]``, clipped to
    +-100 (``cols``, ``scales``: the feature columns and scales, :attr:`DenseAssign.cols`)."""
    m, n = tf.shape[0], uf.shape[0]
    ux, uy, uv, ubusy, usense, ufreq, ukappa = cols[0], cols[1], cols[2], cols[3], cols[4], cols[5], cols[6]
    tx, ty, tready, tdata, tcyc = cols[7], cols[8], cols[9], cols[10], cols[11]
    pos_s, vel_s, time_s, data_s, sense_s = scales[0], scales[1], scales[2], scales[3], scales[4]
    freq_s, cyc_s, rate_s = scales[5], scales[6], scales[7]
    cand = np.zeros((n, n), dtype=np.bool_)
    deg = np.zeros(n)
    for i in range(n):
        for j in range(n):
            cand[i, j] = cand_in[i, j] > 0.5 and link[i, j] * rate_s > 0.0
            deg[i] += cand[i, j]
        deg[i] = max(deg[i], 1.0)
    out = np.empty((m, n, 7))
    tau = np.empty(n)
    for t in range(m):
        data = tf[t, tdata] * data_s
        cyc = tf[t, tcyc] * cyc_s
        for j in range(n):
            tau[j] = uf[j, ukappa] * cyc / max(uf[j, ufreq] * freq_s, 1e-6)  # s per Mbit at j
        for i in range(n):
            dx, dy = tf[t, tx] - uf[i, ux], tf[t, ty] - uf[i, uy]
            dist = math.sqrt(dx * dx + dy * dy)
            fly = dist * pos_s / max(uf[i, uv] * vel_s, 1e-3) / time_s
            busy = fly + uf[i, ubusy]
            start = max(busy, tf[t, tready] + fly)
            t_sen = data / max(uf[i, usense] * sense_s, 1e-6) / time_s
            speed = 0.0
            for j in range(n):
                if uav_mask[j] <= 0.5:
                    continue
                if i == j:
                    tx_ij = 0.0
                elif cand[i, j]:
                    tx_ij = deg[i] / max(link[i, j] * rate_s, 1e-9)
                else:
                    continue  # off the candidate links: 1 / inf
                speed += 1.0 / (tx_ij + tau[j])
            t_aware = data / max(speed, 1e-9) / time_s
            out[t, i, 0] = dist
            out[t, i, 1] = fly
            out[t, i, 2] = busy
            out[t, i, 3] = t_sen
            out[t, i, 4] = data * tau[i] / time_s
            out[t, i, 5] = t_aware
            out[t, i, 6] = start + t_sen + t_aware
    return np.minimum(np.maximum(out, -100.0), 100.0)


@njit(cache=True)
def _head(zt, zu, zg, pair, uav_mask, wq, bq, wk, bk, p1, p1b, p2, p2b):  # pragma: no cover - compiled
    """The assignment head's logits ``[M, N]`` (:class:`~dualgraph.nn.heads.AssignHead`, eq.
    eqAssignmentProb): ``(W_q [z_m, z_G]) . (W_k z_i) / sqrt(D) + psi(e_mi)``; padded UAVs -1e9."""
    m, d = zt.shape
    n = zu.shape[0]
    x = np.empty((m, 2 * d), zt.dtype)
    for t in range(m):
        x[t, :d] = zt[t]
        x[t, d:] = zg
    qh, kh = _affine(x, wq, bq, False), _affine(zu, wk, bk, False)
    ps = _mlp2(pair.reshape(m * n, pair.shape[2]), p1, p1b, p2, p2b)
    s = np.empty((m, n))  # float64 whatever the kernel's dtype
    scale = 1.0 / math.sqrt(d)
    for t in range(m):
        for i in range(n):
            if uav_mask[i] > 0.5:
                acc = 0.0
                for c in range(qh.shape[1]):
                    acc += qh[t, c] * kh[i, c]
                s[t, i] = acc * scale + ps[t * n + i, 0]
            else:
                s[t, i] = NEG
    return s


def _t(w: Any) -> np.ndarray:
    """A torch weight ``[out, in]`` as a contiguous float64 ``[in, out]`` array."""
    return np.ascontiguousarray(w.detach().cpu().double().numpy().T)


def _v(b: Any) -> np.ndarray:
    return np.ascontiguousarray(b.detach().cpu().double().numpy())


def _mlp(seq: Any) -> tuple[np.ndarray, ...]:
    if len(seq) != 3:
        raise ValueError(f"DenseAssign: expects two-layer MLPs, got {len(seq)} modules")
    return _t(seq[0].weight), _v(seq[0].bias), _t(seq[2].weight), _v(seq[2].bias)


DTYPES = ("float32", "float64")  # the kernels' arithmetic (the logits are float64 either way)


def _cast(x: Any, dtype: np.dtype) -> Any:
    """Every float array in ``x`` (nested tuples and lists) as a contiguous ``dtype`` array."""
    if isinstance(x, np.ndarray):
        return np.ascontiguousarray(x, dtype=dtype)
    if isinstance(x, (tuple, list)):
        return type(x)(_cast(v, dtype) for v in x)
    return x


class DenseAssign:
    """The assignment logits of one observation by the compiled blocks of this module (module docstring).

    Args:
        policy: a :class:`~dualgraph.nn.policy.DualGraphPolicy` (any encoder kind, any N and M); its
            weights are copied now.
        dtype: the arithmetic of the encoder and head blocks: ``"float32"`` (default; the torch policy's
            own precision, about 1.5x faster here) or ``"float64"``. The pair features are computed in
            float64 and the logits returned in float64 either way.
    """

    def __init__(self, policy: DualGraphPolicy, dtype: str = "float32"):
        from torch import nn

        if dtype not in DTYPES:
            raise ValueError(f"dtype: must be one of {DTYPES}, got {dtype!r}")
        self.dtype = np.dtype(dtype)

        for name, mod in policy.named_modules():
            if isinstance(mod, nn.LayerNorm) and mod.eps != LN_EPS:
                raise ValueError(f"policy.{name}: LayerNorm eps {mod.eps}, the dense kernel uses {LN_EPS}")
        enc, head = policy.encoder, policy.assign_head
        self.kind = enc.kind
        self.heads = policy.config.heads
        self.n_pair = head.pair[0].in_features
        self.phi_t0, self.phi_u0 = _mlp(enc.phi_t0), _mlp(enc.phi_u0)
        self.uav = [
            (_t(r.w_q.weight), _t(r.w_k.weight), _t(r.w_e.weight), _v(r.a), _t(r.w_u.weight),
             _t(r.w_0.weight), _v(r.w_0.bias), _v(r.norm.weight), _v(r.norm.bias))
            for r in enc.uav_rounds
        ]  # fmt: skip
        self.task = [
            (_t(r.w_p.weight), _t(r.w_s.weight), *_mlp(r.phi), _v(r.norm.weight), _v(r.norm.bias), r.eps)
            for r in enc.task_rounds
        ]
        self.all_node = []
        for layer in enc.all_node:
            if layer.mha is not None:
                proj = (_t(layer.mha.in_proj_weight), _v(layer.mha.in_proj_bias))
                out = (_t(layer.mha.out_proj.weight), _v(layer.mha.out_proj.bias))
            else:  # the ablation's mean through `mix` (the output projection unused)
                d = layer.mix.weight.shape[0]
                proj, out = (_t(layer.mix.weight), _v(layer.mix.bias)), (np.eye(d), np.zeros(d))
            self.all_node.append(
                (_v(layer.n1.weight), _v(layer.n1.bias), *proj, *out, _v(layer.n2.weight), _v(layer.n2.bias),
                 *_mlp(layer.ffn), layer.mha is not None)
            )  # fmt: skip
        self.node_mlp = [_mlp(s) for s in enc.node_mlp]
        self.type_uav, self.type_task = _v(enc.type_uav), _v(enc.type_task)
        self.graph = _mlp(enc.graph)
        self.head = (_t(head.w_q.weight), _v(head.w_q.bias), _t(head.w_k.weight), _v(head.w_k.bias))
        self.pair = _mlp(head.pair)
        for name in ("phi_t0", "phi_u0", "uav", "task", "all_node", "node_mlp", "type_uav", "type_task",
                     "graph", "head", "pair"):  # fmt: skip
            setattr(self, name, _cast(getattr(self, name), self.dtype))
        self.cols = np.asarray(
            [UavFeature.X, UavFeature.Y, UavFeature.V_MAX, UavFeature.SENSING_BUSY, UavFeature.SENSE_RATE,
             UavFeature.CPU_FREQ, UavFeature.KAPPA, TaskFeature.X, TaskFeature.Y, TaskFeature.UNTIL_READY,
             TaskFeature.DATA, TaskFeature.CYCLES_PER_BIT],
            dtype=np.int64,
        )  # fmt: skip  # the columns _pair_features reads, and their scales
        self.scales = np.asarray(
            [POS_SCALE, VEL_SCALE, TIME_SCALE, DATA_SCALE, SENSE_SCALE, FREQ_SCALE, CYCLES_SCALE, RATE_SCALE],
            dtype=np.float64,
        )

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The assignment logits ``[M, N]`` (float64; padded UAV columns -1e9) of one env observation (the
        numpy dict of :func:`dualgraph.env.observation.build_observation`, not batched)."""
        f64 = np.float64
        tf = np.ascontiguousarray(obs["task_features"], dtype=f64)
        uf = np.ascontiguousarray(obs["uav_features"], dtype=f64)
        if tf.ndim != 2 or uf.ndim != 2:
            raise ValueError(f"obs: one observation expected, got task_features of shape {tf.shape}")
        umask = np.ascontiguousarray(obs["uav_mask"], dtype=f64)
        tmask = np.ascontiguousarray(obs["task_mask"], dtype=f64)
        link = np.ascontiguousarray(obs["link_rate"], dtype=f64)
        cand_in = np.ascontiguousarray(obs["candidate_adj"], dtype=f64)
        dt = self.dtype
        pair = _pair_features(tf, uf, link, cand_in, umask, self.cols, self.scales)[..., : self.n_pair]
        pair = np.ascontiguousarray(pair, dtype=dt)
        ub, tb = umask > 0.5, tmask > 0.5
        cand = (cand_in > 0.5) & ub[:, None] & ub[None, :]
        dag = (np.asarray(obs["task_adj"]) > 0.5) & tb[:, None] & tb[None, :]
        edge = np.ascontiguousarray(obs["edge_features"], dtype=dt)
        um, tm = umask.astype(dt)[:, None], tmask.astype(dt)[:, None]
        hu = _mlp2(uf.astype(dt), *self.phi_u0) * um
        ht = _mlp2(tf.astype(dt), *self.phi_t0) * tm
        att = self.kind == "attention"
        for ur, tr in zip(self.uav, self.task, strict=True):
            hu = _uav_round(hu, cand, edge, *ur, self.heads, att) * um
            ht = _task_round(ht, dag, *tr) * tm
        n = hu.shape[0]
        if self.kind == "mlp":
            hu = hu + _mlp2(hu, *self.node_mlp[0])
            ht = ht + _mlp2(ht, *self.node_mlp[1])
        else:
            z = np.concatenate([hu + self.type_uav, ht + self.type_task])
            mask = np.concatenate([ub, tb])
            for layer in self.all_node:
                z = _all_node(z, mask, *layer[:-1], self.heads, layer[-1])
            hu, ht = z[:n], z[n:]
        hu, ht = hu * um, ht * tm
        pool = np.concatenate([hu.sum(0) / max(umask.sum(), 1.0), ht.sum(0) / max(tmask.sum(), 1.0)])
        zg = _mlp2(np.ascontiguousarray(pool[None], dtype=dt), *self.graph)[0]
        return _head(ht, hu, zg, pair, umask, *self.head, *self.pair)


_DENSE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def dense_assign(policy: DualGraphPolicy, dtype: str = "float32") -> DenseAssign:
    """The :class:`DenseAssign` of ``policy`` in ``dtype`` (built once per policy object and dtype, then
    reused)."""
    per = _DENSE.setdefault(policy, {})
    dense = per.get(dtype)
    if dense is None:
        dense = per[dtype] = DenseAssign(policy, dtype)
    return dense
