"""A small neural network for the policy mean mu_theta(x): the general parameterized policy of Section V.

Architecture (Section VII-B): "two hidden layers with 40 units each, with soft rectifying
nonlinearities ... and linear connections to the output". The paper prints the rectifier as
a = log(z + 1); the soft rectifier meant is the softplus a = log(1 + exp(z)), computed here as
``logaddexp(0, z)`` so that it neither overflows nor loses precision for large |z|. ReLU (what the
authors' later code uses) and the identity are available for comparison. The input is whitened,
x_w = (x - x_mean) / x_std, with the statistics of the training inputs stored in the network and
std floored at 1e-3 (as in the authors' code), so that states measured in metres, radians and
newton-metres need no care from the caller. An input without spread in the data (std below the
floor, e.g. a target coordinate that is the same in every sample) gets first-layer weights of 0 and
no training updates: with random weights on it, a 0.01 change of a constant input moved a trained
network's output by several units.

Layers use row vectors: h_{l+1} = a(h_l W_l + b_l) with W_l: (d_l, d_{l+1}), b_l: (d_{l+1},); the last
layer has no activation. Parameters are plain arrays, ``net.params = ((W_0, b_0), ..., (W_L, b_L))``.

Loss (the policy step of Section V-A, line 3 of Algorithm 1): with per-sample weight matrices W_n
(for GPS, lambda_t times the controller's precision C_t^-1),

    L(theta) = 1/N sum_n (mu(x_n) - u_n)^T W_n (mu(x_n) - u_n),

whose gradient is computed by backpropagation written out by hand; ``train`` minimises it with Adam
on minibatches (lr 1e-3, batch 25, the authors' settings), warm-started from the given network.
"""
from dataclasses import dataclass

import numpy as np

from . import validate

ACTIVATIONS = ("softplus", "relu", "linear")
STD_FLOOR = 1e-3


def _act(name, z):
    """a(z): softplus log(1 + e^z) = max(z, 0) + log(1 + e^-|z|) (no overflow), ReLU or the identity."""
    if name == "softplus":
        return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))
    return np.maximum(z, 0.0) if name == "relu" else z


def _dact(name, z, a):
    """a'(z) given a = a(z): softplus' = sigmoid(z) = 1 - e^-a (full relative precision via expm1),
    the ReLU step, or 1."""
    if name == "softplus":
        return -np.expm1(-a)
    return (z > 0).astype(float) if name == "relu" else np.ones_like(z)


@dataclass(frozen=True, eq=False)
class Network:
    """mu(x) = MLP((x - x_mean) / x_std).

    params: sequence of (W_l: (d_l, d_{l+1}), b_l: (d_{l+1},)) with d_0 = dIn, the last pair the linear
    output layer; x_mean, x_std: (dIn,) whitening (x_std > 0); activation: one of ``ACTIVATIONS``.
    """

    params: tuple
    x_mean: np.ndarray
    x_std: np.ndarray
    activation: str = "softplus"

    def __post_init__(self):
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {self.activation!r}")
        x_mean = validate.array("x_mean", self.x_mean, ndim=1)
        x_std = validate.array("x_std", self.x_std, x_mean.shape)
        if np.any(x_std <= 0):
            raise ValueError("x_std must be > 0")
        params, d = [], x_mean.shape[0]
        for l, (W, b) in enumerate(self.params):
            W = validate.array(f"params[{l}] weight", W, (d, None))
            params.append((W, validate.array(f"params[{l}] bias", b, (W.shape[1],))))
            d = W.shape[1]
        if not params or d < 1:
            raise ValueError("params must hold at least the output layer, with dOut >= 1")
        object.__setattr__(self, "params", tuple(params))
        object.__setattr__(self, "x_mean", x_mean)
        object.__setattr__(self, "x_std", x_std)

    @property
    def dIn(self):
        return self.x_mean.shape[0]

    @property
    def dOut(self):
        return self.params[-1][1].shape[0]

    @property
    def hidden(self):
        return tuple(b.shape[0] for _, b in self.params[:-1])


def whitening(X, std_floor=STD_FLOOR):
    """Per-dimension mean and std of inputs X: (N, dIn), the std floored at ``std_floor``: two (dIn,)."""
    X = validate.array("X", X, ndim=2)
    if X.shape[0] < 1:
        raise ValueError("X must hold at least one sample")
    return X.mean(axis=0), np.maximum(X.std(axis=0), validate.positive("std_floor", std_floor))


def init(dIn, dOut, rng, hidden=(40, 40), activation="softplus", X=None, U=None, std_floor=STD_FLOOR):
    """A fresh network dIn -> hidden -> dOut (default: the paper's two softplus layers of 40).

    Weights are Gaussian, drawn from ``rng``: W_l ~ N(0, 2 / d_l) for the hidden layers (He et al.'s
    scale for rectifiers; it trained softplus nets markedly faster than Glorot's 2 / (d_l + d_{l+1}))
    and N(0, 0.01 / d_l) for the output layer, so that the fresh policy is close to a constant.
    Biases are zero, except that the output bias is the mean of U: (N, dOut) when given. Whitening
    comes from X: (N, dIn) when given, otherwise it is the identity (mean 0, std 1); the weights of
    X's columns with std < std_floor are 0.
    """
    validate.rng("rng", rng)
    sizes = [validate.count("dIn", dIn, 1)] + [validate.count(f"hidden[{i}]", h, 1) for i, h in enumerate(hidden)]
    sizes.append(validate.count("dOut", dOut, 1))
    mean, std = ((np.zeros(sizes[0]), np.ones(sizes[0])) if X is None
                 else whitening(validate.array("X", X, (None, sizes[0])), std_floor))
    gains = [2.0] * (len(sizes) - 2) + [0.01]
    params = [(rng.standard_normal((a, b)) * np.sqrt(g / a), np.zeros(b)) for a, b, g in zip(sizes, sizes[1:], gains)]
    if X is not None:
        params[0][0][_flat(X, std_floor)] = 0.0
    if U is not None:
        params[-1] = (params[-1][0], validate.array("U", U, (None, sizes[-1])).mean(axis=0))
    return Network(tuple(params), mean, std, activation)


def rewhiten(net, X, std_floor=STD_FLOOR):
    """``net`` with whitening recomputed from X: (N, dIn), the first layer adjusted so mu(x) is unchanged.

    For warm starts when the training set changes between GPS iterations: with new statistics
    (m', s'), W_0' = diag(s'/s) W_0 and b_0' = b_0 + ((m' - m)/s) W_0 give the same first layer.
    The weights of X's columns with std < std_floor become 0 (mu is unchanged on X, where they are
    constant).
    """
    X = validate.array("X", X, (None, net.dIn))
    mean, std = whitening(X, std_floor)
    W, b = net.params[0]
    first = ((std / net.x_std)[:, None] * W, b + ((mean - net.x_mean) / net.x_std) @ W)
    first[0][_flat(X, std_floor)] = 0.0
    return Network((first,) + net.params[1:], mean, std, net.activation)


def _flat(X, std_floor):
    """Input columns without spread (std < std_floor): their first-layer weights are kept at 0."""
    return np.asarray(X, dtype=float).std(axis=0) < std_floor


def _forward(params, net, X):
    """Output Y: (N, dOut) and cache (hs = [x_w, h_1, ...], zs = [z_1, ...]) of the hidden layers."""
    h = (X - net.x_mean) / net.x_std
    hs, zs = [h], []
    for W, b in params[:-1]:
        zs.append(h @ W + b)
        h = _act(net.activation, zs[-1])
        hs.append(h)
    W, b = params[-1]
    return h @ W + b, (hs, zs)


def _backward(params, net, cache, dY):
    """Backpropagate dL/dY: (N, dOut): ((dL/dW_l, dL/db_l) per layer, dL/dX: (N, dIn))."""
    hs, zs = cache
    grads = [None] * len(params)
    for l in range(len(params) - 1, -1, -1):
        grads[l] = (hs[l].T @ dY, dY.sum(axis=0))
        dY = dY @ params[l][0].T
        if l > 0:
            dY = dY * _dact(net.activation, zs[l - 1], hs[l])
    return grads, dY / net.x_std


def backward(net, cache, dY):
    """Backpropagate dL/dY: (N, dOut) through ``net``, given the cache of ``forward_cache(net, X)``.

    Returns ((dL/dW_l, dL/db_l) per layer, shaped like ``net.params``, and dL/dX: (N, dIn)), the
    pass ``loss_and_grad`` and ``train`` use.
    """
    if not (isinstance(cache, tuple) and len(cache) == 2 and len(cache[0]) == len(net.params)
            and len(cache[1]) == len(net.params) - 1):
        raise ValueError("cache must be the second value of forward_cache(net, X) for this net")
    return _backward(net.params, net, cache, validate.array("dY", dY, (len(cache[0][0]), net.dOut)))


def _inputs(net, X):
    X = validate.array("X", X)
    if X.ndim == 1:
        return validate.array("X", X[None], (1, net.dIn)), True
    return validate.array("X", X, (None, net.dIn)), False


def forward(net, X):
    """Policy mean mu(x) for X: (N, dIn) -> (N, dOut), or one state (dIn,) -> (dOut,)."""
    X, single = _inputs(net, X)
    Y = _forward(net.params, net, X)[0]
    return Y[0] if single else Y


def forward_cache(net, X):
    """mu(X): (N, dOut) and the cache (hs: inputs of each layer, x_w first; zs: hidden pre-activations)."""
    return _forward(net.params, net, validate.array("X", X, (None, net.dIn)))


def _data(net, X, U, W):
    """Check X: (N, dIn), U: (N, dOut) and W: None, (N,) >= 0 or (N, dOut, dOut) symmetric PSD."""
    X = validate.array("X", X, (None, net.dIn))
    N = X.shape[0]
    if N < 1:
        raise ValueError("X must hold at least one sample")
    U = validate.array("U", U, (N, net.dOut))
    if W is None:
        return X, U, None
    W = validate.array("W", W)
    if W.shape == (N,):
        if np.any(W < 0):
            raise ValueError(f"W must be >= 0 (sample {int(np.argmax(W < 0))} is negative)")
        return X, U, W
    W = validate.array("W", W, (N, net.dOut, net.dOut))
    if not np.allclose(W, np.swapaxes(W, 1, 2), rtol=1e-8, atol=1e-10 * (1 + np.abs(W).max())):
        raise ValueError("W must be symmetric")
    W = 0.5 * (W + np.swapaxes(W, 1, 2))
    bad = np.linalg.eigvalsh(W)[:, 0] < -1e-9 * (1 + np.abs(W).max(axis=(1, 2)))
    if np.any(bad):
        raise ValueError(f"W must be positive semi-definite (sample {int(np.argmax(bad))} is not)")
    return X, U, W


def _loss(params, net, X, U, W):
    """Loss, dL/dY: (N, dOut) and the forward cache."""
    Y, cache = _forward(params, net, X)
    R = Y - U
    WR = R if W is None else W[:, None] * R if W.ndim == 1 else np.einsum("nij,nj->ni", W, R)
    return np.sum(R * WR) / len(X), (2.0 / len(X)) * WR, cache


def loss(net, X, U, W=None):
    """L = 1/N sum_n (mu(x_n) - u_n)^T W_n (mu(x_n) - u_n) for X: (N, dIn), U: (N, dOut).

    W: None (identity), (N,) non-negative scalars, or (N, dOut, dOut) symmetric positive
    semi-definite matrices (a zero weight drops a sample).
    """
    return _loss(net.params, net, *_data(net, X, U, W))[0]


def loss_and_grad(net, X, U, W=None):
    """The loss of ``loss`` with its gradients, by backpropagation.

    Returns (L, grads, grad_X): grads holds (dL/dW_l, dL/db_l) shaped like ``net.params``; grad_X:
    (N, dIn) is dL/dx_n, through the whitening.
    """
    L, dY, cache = _loss(net.params, net, *_data(net, X, U, W))
    return (L, *_backward(net.params, net, cache, dY))


def jacobian(net, X):
    """d mu / d x at X: (N, dIn) -> (N, dOut, dIn) (or (dIn,) -> (dOut, dIn)), through the whitening.

    Forward mode: J = W_L^T diag(a'(z_L)) ... W_1^T diag(a'(z_1)) W_0^T diag(1 / x_std), the
    linearisation of the policy about given states.
    """
    X, single = _inputs(net, X)
    _, (hs, zs) = _forward(net.params, net, X)
    N, W0 = len(X), net.params[0][0]
    Jt = np.broadcast_to(W0 / net.x_std[:, None], (N,) + W0.shape)  # (N, dIn, d_1): J transposed
    for (W, _), z, a in zip(net.params[1:], zs, hs[1:]):
        Jt = ((Jt * _dact(net.activation, z, a)[:, None, :]).reshape(-1, W.shape[0]) @ W).reshape(N, net.dIn, -1)
    J = np.swapaxes(Jt, 1, 2)
    return J[0].copy() if single else np.ascontiguousarray(J)


def train(net, X, U, W=None, iterations=3000, batch_size=25, rng=None, lr=1e-3, betas=(0.9, 0.999), eps=1e-8):
    """Minimise ``loss`` with Adam on minibatches, starting from ``net``'s parameters (a warm start).

    X: (N, dIn), U: (N, dOut), W as in ``loss``. Each epoch visits the samples in an order drawn from
    ``rng`` (a ``np.random.Generator``, required), ``batch_size`` at a time (the last incomplete batch
    is skipped); Adam (Kingma & Ba) with step ``lr`` and moment decays ``betas`` starts afresh each
    call. The whitening of ``net`` is kept (see ``rewhiten``). Returns (new network, loss_history:
    (iterations,) minibatch losses before each step). Raises ``FloatingPointError`` naming ``lr``
    if a minibatch loss is not finite or exceeds 1e6 times the first one plus the loss of the best
    constant output (divergence). Input columns of X without spread (std < STD_FLOOR) get no
    first-layer update (see ``init``).
    """
    validate.rng("rng", rng)
    X, U, W = _data(net, X, U, W)
    iterations = validate.count("iterations", iterations, 0)
    B = min(validate.count("batch_size", batch_size, 1), len(X))
    lr, eps = validate.positive("lr", lr), validate.positive("eps", eps)
    b1, b2 = (float(b) for b in betas)
    if not (0 <= b1 < 1 and 0 <= b2 < 1):
        raise ValueError(f"betas must lie in [0, 1), got {betas!r}")
    theta = [a.copy() for layer in net.params for a in layer]
    params = list(zip(theta[0::2], theta[1::2]))  # views of theta, updated in place
    m, v = [np.zeros_like(a) for a in theta], [np.zeros_like(a) for a in theta]
    history, order, pos = np.empty(iterations), rng.permutation(len(X)), 0
    flat = _flat(X, STD_FLOOR)
    R = U - U.mean(axis=0)  # the loss of the best constant: the scale against which divergence is judged
    scale = np.sum(R * (R if W is None else W[:, None] * R if W.ndim == 1 else np.einsum("nij,nj->ni", W, R))) / len(X)
    for it in range(iterations):
        if pos + B > len(X):
            order, pos = rng.permutation(len(X)), 0
        idx, pos = order[pos:pos + B], pos + B
        history[it], dY, cache = _loss(params, net, X[idx], U[idx], None if W is None else W[idx])
        if not (np.isfinite(history[it]) and history[it] <= 1e6 * (history[0] + scale)):
            raise FloatingPointError(f"training diverged at iteration {it} (minibatch loss {history[it]:.3g}, "
                                     f"{history[0]:.3g} at the start); lower lr = {lr:g}")
        grads = [g for layer in _backward(params, net, cache, dY)[0] for g in layer]
        grads[0][flat] = 0.0  # inputs without spread in X stay out of the network
        c1, c2 = 1.0 - b1 ** (it + 1), 1.0 - b2 ** (it + 1)
        for p, g, mi, vi in zip(theta, grads, m, v):
            mi += (1.0 - b1) * (g - mi)  # m <- b1 m + (1 - b1) g
            vi += (1.0 - b2) * (g * g - vi)
            p -= lr * (mi / c1) / (np.sqrt(vi / c2) + eps)
    return Network(tuple(params), net.x_mean, net.x_std, net.activation), history
