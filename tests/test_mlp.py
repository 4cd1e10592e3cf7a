import numpy as np
import pytest

from minigps import mlp

D_IN, D_OUT, N = 3, 2, 7


def target(X):
    """A smooth nonlinear map R^2 -> R^2."""
    return np.stack([np.sin(2 * X[:, 0]) + 0.5 * X[:, 1] ** 2, np.cos(X[:, 0] * X[:, 1]) - X[:, 1]], axis=1)


def weights(kind, rng, n=N, d=D_OUT):
    if kind == "none":
        return None
    if kind == "scalar":
        return rng.uniform(0.1, 2.0, n)
    A = rng.standard_normal((n, d, d))
    return A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(d)


def small_problem(activation, seed=0):
    rng = np.random.default_rng(seed)
    X = 3.0 * rng.standard_normal((N, D_IN)) + 5.0
    net = mlp.init(D_IN, D_OUT, rng, hidden=(5, 4), activation=activation, X=X)
    # larger output weights than the default init, so every layer matters in the check
    net = mlp.Network(net.params[:-1] + ((rng.standard_normal((4, D_OUT)), rng.standard_normal(D_OUT)),),
                      net.x_mean, net.x_std, activation)
    return net, X, rng.standard_normal((N, D_OUT)), rng


def replace(net, l, j, value):
    params = [list(p) for p in net.params]
    params[l][j] = value
    return mlp.Network(tuple(map(tuple, params)), net.x_mean, net.x_std, net.activation)


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12)


@pytest.mark.parametrize("activation", mlp.ACTIVATIONS)
@pytest.mark.parametrize("kind", ["none", "scalar", "matrix"])
def test_gradients_match_finite_differences(activation, kind):
    net, X, U, rng = small_problem(activation)
    W = weights(kind, rng)
    L, grads, grad_X = mlp.loss_and_grad(net, X, U, W)
    assert L == pytest.approx(mlp.loss(net, X, U, W), rel=1e-12)
    h = 1e-6
    for l, layer in enumerate(net.params):
        for j, P in enumerate(layer):
            fd = np.zeros_like(P)
            for i in np.ndindex(P.shape):
                E = np.zeros_like(P)
                E[i] = h
                fd[i] = (mlp.loss(replace(net, l, j, P + E), X, U, W)
                         - mlp.loss(replace(net, l, j, P - E), X, U, W)) / (2 * h)
            assert rel_err(grads[l][j], fd) < 1e-6, (l, j)
    fd_X = np.zeros_like(X)
    for i in np.ndindex(X.shape):
        E = np.zeros_like(X)
        E[i] = h * net.x_std[i[1]]
        fd_X[i] = (mlp.loss(net, X + E, U, W) - mlp.loss(net, X - E, U, W)) / (2 * E[i])
    assert rel_err(grad_X, fd_X) < 1e-6


@pytest.mark.parametrize("activation", mlp.ACTIVATIONS)
def test_jacobian_matches_finite_differences_and_the_input_gradient(activation):
    net, X, U, rng = small_problem(activation)
    J = mlp.jacobian(net, X)
    assert J.shape == (N, D_OUT, D_IN)
    fd = np.zeros_like(J)
    for k in range(D_IN):
        e = np.zeros(D_IN)
        e[k] = 1e-6 * net.x_std[k]
        fd[:, :, k] = (mlp.forward(net, X + e) - mlp.forward(net, X - e)) / (2 * e[k])
    assert rel_err(J, fd) < 1e-6
    np.testing.assert_allclose(mlp.jacobian(net, X[3]), J[3])
    np.testing.assert_allclose(mlp.forward(net, X[3]), mlp.forward(net, X)[3])
    # chain rule: dL/dx_n = J_n^T (2/N) W_n (mu_n - u_n)
    W = weights("matrix", rng)
    _, _, grad_X = mlp.loss_and_grad(net, X, U, W)
    R = mlp.forward(net, X) - U
    np.testing.assert_allclose(grad_X, np.einsum("noi,nop,np->ni", J, W, R) * 2 / N, rtol=1e-10, atol=1e-12)


def test_softplus_is_stable_for_large_inputs():
    z = np.array([-1000.0, -700.0, -30.0, 0.0, 30.0, 1000.0])
    with np.errstate(over="raise", invalid="raise"):
        a = mlp._act("softplus", z)
        da = mlp._dact("softplus", z, a)
    np.testing.assert_allclose(a, [0.0, np.exp(-700.0), np.exp(-30.0), np.log(2.0), 30.0, 1000.0], rtol=1e-12)
    np.testing.assert_allclose(da, [0.0, np.exp(-700.0), 1 / (1 + np.exp(30.0)), 0.5, 1 / (1 + np.exp(-30.0)), 1.0],
                               rtol=1e-12)


@pytest.mark.parametrize("activation", ["softplus", "relu"])
def test_fits_a_smooth_2d_map(activation):
    rng = np.random.default_rng(0)
    X = rng.uniform(-1.5, 1.5, (2000, 2))
    U = target(X)
    net = mlp.init(2, 2, rng, activation=activation, X=X, U=U)
    assert net.hidden == (40, 40) and net.dIn == 2 and net.dOut == 2
    net, history = mlp.train(net, X, U, iterations=2000, batch_size=50, rng=rng, lr=1e-2)
    X_test = rng.uniform(-1.5, 1.5, (1000, 2))
    rms = np.sqrt(np.mean((mlp.forward(net, X_test) - target(X_test)) ** 2))
    assert rms < 0.05 * U.std()
    assert history.shape == (2000,) and history[-100:].mean() < 0.01 * history[:10].mean()


def test_recovers_a_linear_map():
    rng = np.random.default_rng(1)
    A, c = rng.standard_normal((4, 3)), rng.standard_normal(3)
    X = rng.standard_normal((500, 4))
    U = X @ A + c
    net, _ = mlp.train(mlp.init(4, 3, rng, hidden=(), X=X), X, U, iterations=1000, rng=rng, lr=1e-2)
    W, b = net.params[0]
    # undo the whitening: mu(x) = ((x - m) / s) W + b
    np.testing.assert_allclose(W / net.x_std[:, None], A, atol=1e-6)
    np.testing.assert_allclose(b - (net.x_mean / net.x_std) @ W, c, atol=1e-6)
    for seed in (2, 3):  # a deep linear net: its Jacobian is the map
        deep = mlp.init(4, 3, np.random.default_rng(seed), hidden=(10, 10), activation="linear", X=X)
        deep, _ = mlp.train(deep, X, U, iterations=1000, batch_size=100, rng=np.random.default_rng(seed), lr=3e-3)
        np.testing.assert_allclose(mlp.jacobian(deep, X[:5]), np.broadcast_to(A.T, (5, 3, 4)), atol=1e-6)


@pytest.mark.parametrize("kind", ["scalar", "matrix"])
def test_zero_weight_drops_a_sample(kind):
    net, X, U, rng = small_problem("softplus")
    W = weights(kind, rng)
    W[2] = 0.0
    U_bad = U.copy()
    U_bad[2] = 1e6
    L, grads, grad_X = mlp.loss_and_grad(net, X, U_bad, W)
    keep = np.arange(N) != 2
    L0, grads0, grad_X0 = mlp.loss_and_grad(net, X[keep], U[keep], W[keep])
    scale = (N - 1) / N  # the loss is a mean over all N samples
    assert L == pytest.approx(scale * L0, rel=1e-12)
    for g, g0 in zip(grads, grads0):
        np.testing.assert_allclose(g[0], scale * g0[0], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(g[1], scale * g0[1], rtol=1e-10, atol=1e-14)
    assert np.all(grad_X[2] == 0) and np.allclose(grad_X[keep], scale * grad_X0)


def test_weight_matrices_weigh_output_directions():
    net, X, U, rng = small_problem("relu")
    s = rng.uniform(0.5, 2.0, N)
    L_scalar = mlp.loss_and_grad(net, X, U, s)
    L_matrix = mlp.loss_and_grad(net, X, U, s[:, None, None] * np.eye(D_OUT))
    assert L_scalar[0] == pytest.approx(L_matrix[0], rel=1e-12)
    np.testing.assert_allclose(L_scalar[2], L_matrix[2], rtol=1e-12)
    # W = diag(1, 0): the second output is not fitted at all
    W = np.broadcast_to(np.diag([1.0, 0.0]), (N, 2, 2))
    U2 = U.copy()
    U2[:, 1] += 100.0
    assert mlp.loss(net, X, U, W) == pytest.approx(mlp.loss(net, X, U2, W), rel=1e-12)
    Y = mlp.forward(net, X)
    assert mlp.loss(net, X, U, W) == pytest.approx(np.mean((Y[:, 0] - U[:, 0]) ** 2), rel=1e-12)


def test_whitening_makes_input_units_irrelevant():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1.5, 1.5, (1000, 2))
    U = target(X)
    offset, scale = np.array([1e6, -3e4]), np.array([1e4, 1e-2])
    X_big = X * scale + offset
    rms = []
    for inputs in (X, X_big):
        net = mlp.init(2, 2, np.random.default_rng(3), hidden=(20, 20), X=inputs, U=U)
        net, _ = mlp.train(net, inputs, U, iterations=600, batch_size=50, rng=np.random.default_rng(4), lr=1e-2)
        rms.append(np.sqrt(np.mean((mlp.forward(net, inputs) - U) ** 2)))
    assert rms[1] < 0.1 and rms[1] == pytest.approx(rms[0], rel=1e-3)
    # a constant input dimension: std floored, no NaN
    X_const = np.column_stack([X, np.full(len(X), 7.0)])
    net = mlp.init(3, 2, rng, X=X_const)
    assert net.x_std[2] == mlp.STD_FLOOR and np.all(np.isfinite(mlp.forward(net, X_const)))


def test_rewhiten_keeps_the_function():
    net, X, U, rng = small_problem("softplus")
    X_new = 10.0 * rng.standard_normal((20, D_IN)) - 4.0
    net2 = mlp.rewhiten(net, X_new)
    np.testing.assert_allclose(net2.x_mean, X_new.mean(axis=0))
    np.testing.assert_allclose(mlp.forward(net2, X_new), mlp.forward(net, X_new), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(mlp.jacobian(net2, X), mlp.jacobian(net, X), rtol=1e-9, atol=1e-12)


def test_training_is_deterministic_and_warm_starts():
    rng = np.random.default_rng(5)
    X = rng.uniform(-1.5, 1.5, (300, 2))
    U = target(X)
    runs = [mlp.train(mlp.init(2, 2, np.random.default_rng(6), X=X), X, U, iterations=200,
                      rng=np.random.default_rng(7)) for _ in range(2)]
    for (a, b) in zip(runs[0][0].params, runs[1][0].params):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert np.array_equal(runs[0][1], runs[1][1])
    net, history = runs[0]
    more, history2 = mlp.train(net, X, U, iterations=200, rng=rng)
    assert history2[:20].mean() < 0.5 * history[:20].mean()  # continues, not restarts
    zero, empty = mlp.train(net, X, U, iterations=0, rng=rng)
    assert empty.shape == (0,) and all(np.array_equal(p[0], q[0]) for p, q in zip(zero.params, net.params))


def test_bad_input_raises():
    net, X, U, rng = small_problem("softplus")
    with pytest.raises(ValueError, match="X"):
        mlp.forward(net, X[:, :2])
    with pytest.raises(ValueError, match="U"):
        mlp.loss(net, X, U[:-1])
    with pytest.raises(ValueError, match="W"):
        mlp.loss(net, X, U, np.ones((N, 3, 3)))
    for arr in ("X", "U", "W"):
        data = {"X": X.copy(), "U": U.copy(), "W": np.ones(N)}
        data[arr][0] = np.nan
        with pytest.raises(ValueError, match=arr):
            mlp.loss_and_grad(net, data["X"], data["U"], data["W"])
    with pytest.raises(ValueError, match="W must be >= 0"):
        mlp.loss(net, X, U, -np.ones(N))
    W = np.broadcast_to(np.eye(D_OUT), (N, D_OUT, D_OUT)).copy()
    W[4] = np.diag([1.0, -1.0])
    with pytest.raises(ValueError, match="W must be positive semi-definite.*sample 4"):
        mlp.loss(net, X, U, W)
    W[4] = [[1.0, 2.0], [0.0, 1.0]]
    with pytest.raises(ValueError, match="W must be symmetric"):
        mlp.loss(net, X, U, W)
    with pytest.raises(ValueError, match="hidden"):
        mlp.init(3, 2, rng, hidden=(40, 0))
    with pytest.raises(ValueError, match="dOut"):
        mlp.init(3, 0, rng)
    with pytest.raises(ValueError, match="activation"):
        mlp.init(3, 2, rng, activation="tanh")
    with pytest.raises(ValueError, match="X"):
        mlp.init(3, 2, rng, X=np.ones((5, 4)))
    with pytest.raises(ValueError, match="batch_size"):
        mlp.train(net, X, U, batch_size=0, rng=rng)
    with pytest.raises(ValueError, match="iterations"):
        mlp.train(net, X, U, iterations=2.5, rng=rng)
    with pytest.raises(ValueError, match="lr"):
        mlp.train(net, X, U, lr=0.0, rng=rng)
    with pytest.raises(ValueError, match="betas"):
        mlp.train(net, X, U, betas=(0.9, 1.0), rng=rng)
    with pytest.raises(TypeError, match="rng"):
        mlp.train(net, X, U)
    with pytest.raises(ValueError, match="params"):
        mlp.Network(((np.ones((4, 2)), np.zeros(2)),), np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="x_std"):
        mlp.Network(net.params, net.x_mean, np.zeros(D_IN))
    with pytest.raises(FloatingPointError, match="lower lr"), np.errstate(over="ignore"):
        mlp.train(net, X, 1e200 * U, rng=rng)
