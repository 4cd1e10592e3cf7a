"""Guided policy search (Algorithm 1) and its pieces, on linear systems with known answers."""
import numpy as np
import pytest

from minigps import gps, mlp
from minigps.linear_gaussian import LinearGaussianController
from minigps.marginals import forward
from minigps.trajopt import Settings, initial_controller, sample
from problems import random_controller, random_dynamics
from test_trajopt import PointMass, quadratic_cost


def test_weighted_regression_recovers_a_known_linear_policy_exactly():
    rng = np.random.default_rng(0)
    A, b = rng.standard_normal((3, 5)), rng.standard_normal(3)
    X = rng.standard_normal((200, 5))
    G = rng.standard_normal((200, 3, 3))
    W = G @ np.swapaxes(G, 1, 2) + 0.1 * np.eye(3)
    fitted = gps.LinearPolicy(np.zeros((3, 5)), np.zeros(3)).fit(X, X @ A.T + b, W)
    np.testing.assert_allclose(fitted.A, A, atol=1e-6)
    np.testing.assert_allclose(fitted.b, b, atol=1e-6)
    # the weights matter: with noisy labels, a zero-weight sample does not move the fit
    U = X @ A.T + b
    U[0] += 100.0
    W[0] = 0.0
    refit = gps.LinearPolicy(np.zeros((3, 5)), np.zeros(3)).fit(X, U, W)
    np.testing.assert_allclose(refit.A, A, atol=1e-6)


def test_policy_step_matches_the_controllers_mean_and_precision_weighted_covariance():
    rng = np.random.default_rng(1)
    c = LinearGaussianController.constant(6, rng.standard_normal((2, 4)), rng.standard_normal(2), np.diag([0.5, 2.0]))
    states = rng.standard_normal((1, 6, 30, 4))
    lam = rng.uniform(0.5, 2.0, size=(1, 6))
    policy, Sigma = gps.policy_step(gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)), [c], states, lam, rng)
    np.testing.assert_allclose(policy.A, c.K[0], atol=1e-6)
    np.testing.assert_allclose(Sigma, c.C[0])
    # the paper's KL is then zero
    kl = gps.policy_kl(policy, Sigma, c, states[0])
    np.testing.assert_allclose(kl, 0.0, atol=1e-9)


def test_policy_kl_matches_the_gaussian_formula():
    rng = np.random.default_rng(2)
    c = random_controller(rng, T=4)
    policy = gps.LinearPolicy(rng.standard_normal((2, 4)), rng.standard_normal(2))
    Sigma = np.array([[0.7, 0.1], [0.1, 0.4]])
    x = rng.standard_normal((4, 1, 4))
    kl = gps.policy_kl(policy, Sigma, c, x)
    for t in range(4):
        m1, m2, S1, S2 = policy(x[t])[0], c.K[t] @ x[t, 0] + c.k[t], Sigma, c.C[t]
        P2 = np.linalg.inv(S2)
        want = 0.5 * (np.trace(P2 @ S1) - 2 + np.log(np.linalg.det(S2) / np.linalg.det(S1)) + (m1 - m2) @ P2 @ (m1 - m2))
        assert np.isclose(kl[t], want)


def test_synthetic_samples_have_the_marginals_mean_and_covariance():
    rng = np.random.default_rng(3)
    dyn, c = random_dynamics(rng, T=8), random_controller(rng, T=8)
    n = 20000
    S = gps.synthetic_states(c, dyn, n, np.random.default_rng(4))
    mu, Sigma = forward(c, dyn)
    sd = np.sqrt(np.diagonal(Sigma[:, :4, :4], axis1=1, axis2=2))
    assert S.shape == (8, n, 4)
    assert np.all(np.abs(S.mean(1) - mu[:, :4]) < 4.5 * sd / np.sqrt(n))
    emp = np.einsum("tni,tnj->tij", S - S.mean(1, keepdims=True), S - S.mean(1, keepdims=True)) / (n - 1)
    se = np.sqrt((np.einsum("ti,tj->tij", sd**2, sd**2) + Sigma[:, :4, :4] ** 2) / n)
    assert np.all(np.abs(emp - Sigma[:, :4, :4]) < 5 * se)


def test_linearize_is_exact_for_a_linear_policy():
    rng = np.random.default_rng(5)
    policy = gps.LinearPolicy(rng.standard_normal((2, 3)), rng.standard_normal(2))
    K, k = gps.linearize(policy, rng.standard_normal((5, 40, 3)))
    np.testing.assert_allclose(K, np.broadcast_to(policy.A, K.shape), atol=1e-4)
    np.testing.assert_allclose(k, np.broadcast_to(policy.b, k.shape), atol=1e-4)


@pytest.fixture(scope="module")
def point_mass_gps():
    env = PointMass()
    env.starts = [np.array([1.0, -0.5]), np.array([-0.6, 0.8]), np.array([0.7, 0.9])]
    cost = quadratic_cost(env)
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0) for _ in env.starts]
    result = gps.train(env, cost, init, gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)), Settings(iterations=15),
                       np.random.default_rng(0))
    return env, cost, result


def test_gps_drives_the_policy_kl_to_zero(point_mass_gps):
    env, cost, result = point_mass_gps
    kl = result.history.column("policy_kl").reshape(15, 3)
    print("policy KL per iteration (sum over conditions):", np.round(kl.sum(1), 3))
    assert kl[-1].sum() < 0.05 * kl.max(0).sum()
    assert np.all(kl[-1] < 0.05)
    assert np.all(np.diff(result.history.column("lam").reshape(15, 3), axis=0) >= 0)


def test_policy_cost_approaches_the_controllers(point_mass_gps):
    env, cost, result = point_mass_gps
    for cond, c in enumerate(result.controllers):
        X, U = sample(env, result.policy, cond, 200, np.random.default_rng(1))
        Xc, Uc = sample(env, c, cond, 200, np.random.default_rng(1))
        own, traj = cost(X, U).sum(1).mean(), cost(Xc, Uc).sum(1).mean()
        print(f"condition {cond}: policy {own:.3f}, controller {traj:.3f}")
        assert own < 1.02 * traj


def test_network_policy_fits_the_controllers():
    """One policy step with the MLP: the network reproduces a linear-Gaussian controller's mean."""
    rng = np.random.default_rng(6)
    c = LinearGaussianController.constant(10, 0.5 * rng.standard_normal((2, 4)), rng.standard_normal(2), 0.1 * np.eye(2))
    states = rng.standard_normal((1, 10, 50, 4))
    net = mlp.init(4, 2, rng, X=states.reshape(-1, 4))
    policy, _ = gps.policy_step(gps.NetworkPolicy(net, iterations=1500, lr=3e-3), [c], states, np.ones((1, 10)), rng)
    test = rng.standard_normal((200, 4))
    err = policy(test) - (test @ c.K[0].T + c.k[0])
    print("network policy RMS error", np.sqrt((err**2).mean()))
    assert np.sqrt((err**2).mean()) < 0.1


class SensorPointMass(PointMass):
    """The point mass with two more state entries, a noisy sensor reading the policy is not given."""

    dX = 6
    starts = [np.array([1.0, -0.5]), np.array([-0.6, 0.8]), np.array([0.7, 0.9])]

    def reset(self, condition, rng):
        return np.concatenate([super().reset(condition, rng), 0.1 * rng.standard_normal(2)])

    def step(self, u):
        return np.concatenate([super().step(u), 0.1 * self.rng.standard_normal(2)])


def test_a_policy_that_sees_only_part_of_the_state_trains_and_linearises_consistently():
    env = SensorPointMass()
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0) for _ in env.starts]
    result = gps.train(env, quadratic_cost(env), init, gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)),
                       Settings(iterations=12), np.random.default_rng(0), observe=lambda X: X[:, :4])
    pi = result.policy
    assert pi.mean.A.shape == (2, 4)
    kl = result.history.column("policy_kl").reshape(12, 3)
    print("policy KL per iteration (sum over conditions), policy without the sensor:", np.round(kl.sum(1), 3))
    assert kl[-1].sum() < 0.05 * kl.max(0).sum()
    # the linearisation in x: the policy's gains on the state it sees, zero on the sensor it does not
    K, k = gps.linearize(pi, np.random.default_rng(1).standard_normal((env.T, 40, env.dX)))
    np.testing.assert_allclose(K[..., :4], np.broadcast_to(pi.mean.A, K[..., :4].shape), atol=1e-4)
    np.testing.assert_allclose(K[..., 4:], 0.0, atol=1e-4)
    np.testing.assert_allclose(k, np.broadcast_to(pi.mean.b, k.shape), atol=1e-4)
    for cond, c in enumerate(result.controllers):
        X, U = sample(env, pi, cond, 200, np.random.default_rng(1))
        Xc, Uc = sample(env, c, cond, 200, np.random.default_rng(1))
        assert quadratic_cost(env)(X, U).sum(1).mean() < 1.05 * quadratic_cost(env)(Xc, Uc).sum(1).mean()


def test_one_gps_iteration_from_its_pieces_is_the_loop():
    """gps.iteration, spelled out with its public pieces, gives the same controllers, policy and multipliers."""
    from minigps.trajopt import ConditionState, fit_condition, finish_condition
    env, settings = PointMass(), Settings(n_samples=3, inner=1, n_synthetic=5)
    cost = quadratic_cost(env)
    states = [ConditionState(initial_controller(env.T, env.dX, env.dU, variance=1.0), 1.0, 3) for _ in env.starts]
    pi0 = gps.GaussianPolicy(gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)))
    want, _, want_pi = gps.iteration(env, cost, states, pi0, np.random.default_rng(3), settings)
    rng = np.random.default_rng(3)
    fitted = [fit_condition(env, cost, c, s, rng, settings) for c, s in enumerate(states)]
    lam = np.full((2, env.T), settings.lam0)
    S = [gps.training_states(s.controller, s, 5, rng) for s in fitted]
    mean, Sigma_pi = gps.policy_step(pi0.mean, [s.controller for s in fitted], S, lam, rng)
    pi = gps.GaussianPolicy(mean, Sigma_pi)
    for c, s, l, x, w in zip(range(2), fitted, lam, S, want):
        new, info = gps.trajectory_step(pi, l, s, x)
        kl = gps.policy_kl(pi, Sigma_pi, new, gps.synthetic_states(new, s.fit.dynamics, 10, rng))
        got, _ = finish_condition(env, c, s, new, info, 0, settings)
        np.testing.assert_array_equal(got.controller.K, w.controller.K)
        np.testing.assert_array_equal(l + kl, w.lam)
    np.testing.assert_array_equal(pi.mean.A, want_pi.mean.A)
    np.testing.assert_array_equal(Sigma_pi, want_pi.Sigma_pi)


def _c(T=4, dX=3, dU=2):
    return LinearGaussianController.constant(T, np.zeros((dU, dX)), np.zeros(dU), np.eye(dU))


def _lin(dU=2, dO=3):
    return gps.LinearPolicy(np.zeros((dU, dO)), np.zeros(dU))


def _gps_train(**kw):
    env = PointMass()
    args = dict(env=env, cost=quadratic_cost(env), controllers=[initial_controller(40, 4, 2, 1.0)],
                policy=_lin(2, 4), settings=Settings(iterations=1), rng=np.random.default_rng(0))
    args.update(kw)
    return gps.train(**args)


def _state_with_fit():
    from minigps.trajopt import ConditionState, fit_condition
    env = PointMass()
    s = ConditionState(initial_controller(40, 4, 2, 1.0), 1.0, 2)
    return fit_condition(env, quadratic_cost(env), 0, s, np.random.default_rng(0), Settings())


RNG = np.random.default_rng
S = np.zeros((4, 5, 3))
GOOD_SIGMA = np.eye(2)

BAD_INPUTS = [  # (what a careless user calls, the error type, a pattern the message must contain)
    (lambda: gps.policy_kl(_lin(), -np.eye(2), _c(), S), ValueError, "Sigma_pi must be positive definite"),
    (lambda: gps.policy_kl(_lin(), np.array([[1.0, 2.0], [2.0, 1.0]]), _c(), S), ValueError, "Sigma_pi"),
    (lambda: gps.policy_kl(_lin(), np.array([[1.0, 0.5], [0.0, 1.0]]), _c(), S), ValueError, "Sigma_pi must be symm"),
    (lambda: gps.policy_kl(_lin(), np.eye(3), _c(), S), ValueError, "Sigma_pi must have shape"),
    (lambda: gps.policy_kl(_lin(), np.full((2, 2), np.nan), _c(), S), ValueError, "Sigma_pi"),
    (lambda: gps.policy_kl(_lin(), GOOD_SIGMA, _c(), np.zeros((4, 5, 2))), ValueError, "states must have shape"),
    (lambda: gps.policy_kl(_lin(), GOOD_SIGMA, _c(), np.zeros((3, 5, 3))), ValueError, "states must have shape"),
    (lambda: gps.policy_kl(_lin(), GOOD_SIGMA, _c(), np.zeros((4, 3))), ValueError, "states"),
    (lambda: gps.policy_kl(_lin(), GOOD_SIGMA, np.eye(2), S), TypeError, "controller"),
    (lambda: gps.policy_covariance([_c()], np.zeros((1, 4))), ValueError, "lam must be >= 0 with a positive sum"),
    (lambda: gps.policy_covariance([_c()], -np.ones((1, 4))), ValueError, "lam"),
    (lambda: gps.policy_covariance([_c()], np.ones(4)), ValueError, "lam must have shape"),
    (lambda: gps.policy_covariance([_c(), _c()], np.ones((1, 4))), ValueError, "lam must have shape"),
    (lambda: gps.policy_covariance([], np.ones((0, 4))), ValueError, "controllers"),
    (lambda: gps.policy_covariance([_c()], np.full((1, 4), np.nan)), ValueError, "lam"),
    (lambda: gps.policy_step(_lin(), [_c()], [S, S], np.ones((1, 4)), RNG(0)), ValueError, "states"),
    (lambda: gps.policy_step(_lin(), [_c()], [np.zeros((4, 5, 2))], np.ones((1, 4)), RNG(0)), ValueError,
     r"states\[0\] must have shape"),
    (lambda: gps.policy_step(_lin(), [_c()], [S], np.zeros((1, 4)), RNG(0)), ValueError, "lam"),
    (lambda: gps.policy_step(_lin(), [_c()], [S], np.ones((1, 4)), RNG(0), observe=lambda X: X[:2]), ValueError,
     "observe"),
    (lambda: gps.LinearPolicy(np.zeros(3), np.zeros(2)), ValueError, r"\bA must"),
    (lambda: gps.LinearPolicy(np.zeros((2, 3)), np.zeros(3)), ValueError, r"\bb must have shape"),
    (lambda: _lin()(np.zeros((5, 4))), ValueError, r"\bX must have shape"),
    (lambda: _lin().fit(np.zeros((5, 3)), np.zeros((5, 2)), np.ones((5, 2))), ValueError, r"\bW must have shape"),
    (lambda: _lin().fit(np.zeros((5, 3)), np.zeros((4, 2)), np.ones((5, 2, 2))), ValueError, r"\bU must have shape"),
    (lambda: gps.NetworkPolicy("net"), TypeError, "net"),
    (lambda: gps.NetworkPolicy(mlp.init(3, 2, RNG(0)), lr=0.0), ValueError, "lr"),
    (lambda: gps.NetworkPolicy(mlp.init(3, 2, RNG(0)), iterations=0), ValueError, "iterations"),
    (lambda: gps.NetworkPolicy(mlp.init(3, 2, RNG(0)), batch_size=0), ValueError, "batch_size"),
    (lambda: gps.GaussianPolicy(lambda X: X), TypeError, "policy"),
    (lambda: gps.GaussianPolicy(_lin(), -np.eye(2)), ValueError, "Sigma_pi"),
    (lambda: gps.GaussianPolicy(_lin(), observe="x[:2]"), TypeError, "observe"),
    (lambda: gps.GaussianPolicy(_lin(), GOOD_SIGMA, observe=lambda X: X[0])(np.zeros((5, 3))), ValueError, "observe"),
    (lambda: gps.GaussianPolicy(_lin()).act(0, np.zeros(3), RNG(0)), ValueError, "Sigma_pi"),
    (lambda: gps.GaussianPolicy(_lin(), GOOD_SIGMA).act(0, np.zeros(3), 0), TypeError, "rng"),
    (lambda: gps.GaussianPolicy(_lin(), GOOD_SIGMA)(np.full((1, 3), np.nan)), ValueError, r"\bX contains NaN"),
    (lambda: gps.synthetic_states(random_controller(RNG(0), T=8), random_dynamics(RNG(0), T=8), 0, RNG(0)),
     ValueError, r"\bn must"),
    (lambda: gps.synthetic_states(random_controller(RNG(0), T=8), random_dynamics(RNG(0), T=8), 5, 0),
     TypeError, "rng"),
    (lambda: gps.linearize(_lin(), np.zeros((4, 3))), ValueError, "states must have 3 dimensions"),
    (lambda: gps.linearize(_lin(), S, reg=-1.0), ValueError, "reg"),
    (lambda: gps.training_states(_c(), __import__("minigps").trajopt.ConditionState(_c(), 1.0, 2), 5, RNG(0)),
     ValueError, "fit"),
    (lambda: gps.trajectory_step(gps.GaussianPolicy(_lin(2, 4), GOOD_SIGMA), np.ones(3), _state_with_fit(),
                                 np.zeros((40, 5, 4))), ValueError, "lam must have shape"),
    (lambda: gps.trajectory_step(_lin(2, 4), np.ones(40), _state_with_fit(), np.zeros((40, 5, 4))), TypeError, "policy"),
    (lambda: gps.trajectory_step(gps.GaussianPolicy(_lin(2, 4), GOOD_SIGMA), np.ones(40), _state_with_fit(),
                                 np.zeros((40, 5, 3))), ValueError, "states must have shape"),
    (lambda: gps.iteration(PointMass(), quadratic_cost(PointMass()), [], _lin(2, 4), RNG(0), Settings()), TypeError,
     "policy"),
    (lambda: _gps_train(policy=_lin(3, 4)), ValueError, "policy maps one state to an action of shape"),
    (lambda: _gps_train(policy=_lin(2, 3)), ValueError, "policy cannot take the"),
    (lambda: _gps_train(policy=gps.NetworkPolicy(mlp.init(3, 2, RNG(0)))), ValueError, "policy cannot take the"),
    (lambda: _gps_train(policy=lambda X: X), TypeError, "policy"),
    (lambda: _gps_train(observe=3), TypeError, "observe"),
    (lambda: _gps_train(policy=_lin(2, 2), observe=lambda X: X[:, :2].T), ValueError, "observe"),
    (lambda: _gps_train(controllers=[]), ValueError, "controllers"),
    (lambda: _gps_train(controllers=[initial_controller(50, 4, 2, 1.0)]), ValueError, r"controllers\[0\] has T"),
    (lambda: _gps_train(settings=15), TypeError, "settings"),
    (lambda: _gps_train(settings=Settings(iterations=1, lam0=-1.0)), ValueError, "lam0"),
    (lambda: _gps_train(rng=None), TypeError, "rng"),
]


@pytest.mark.parametrize("call, error, names", BAD_INPUTS, ids=[f"case{i}" for i in range(len(BAD_INPUTS))])
def test_bad_input_raises_a_clear_error_naming_it(call, error, names):
    with pytest.raises(error, match=names):
        call()


def _diverging_problem(radius=2.97):
    # Fitted time-invariant dynamics with an unstable closed loop (as the ring's GPS seed 0 met at
    # iteration 2: spectral radius 2.97): the predicted state covariance grows as radius^(2t) until
    # its round-off has negative eigenvalues and it cannot be factored.
    from minigps.linear_gaussian import LinearGaussianDynamics
    dX, dU, T = 12, 3, 60
    rng = np.random.default_rng(0)
    A = rng.standard_normal((dX, dX))
    A *= radius / np.max(np.abs(np.linalg.eigvals(A)))
    dyn = LinearGaussianDynamics.time_invariant(T, A, 0.1 * rng.standard_normal((dX, dU)), noise=1e-6 * np.eye(dX),
                                                Sigma0=1e-9 * np.eye(dX))
    ctl = LinearGaussianController(np.zeros((T, dU, dX)), np.zeros((T, dU)), np.tile(1e-4 * np.eye(dU), (T, 1, 1)))
    return ctl, dyn


def test_synthetic_states_on_a_diverging_marginal_names_the_step():
    ctl, dyn = _diverging_problem()
    with pytest.raises(gps.DivergingMarginalError, match=r"diverges at t=\d+") as err:
        gps.synthetic_states(ctl, dyn, 5, np.random.default_rng(1))
    assert isinstance(err.value, ValueError) and not isinstance(err.value, np.linalg.LinAlgError)
    # the step it names is the first whose covariance numpy cannot factor, and all before it can be
    _, Sigma = forward(ctl, dyn)
    S = Sigma[:, :12, :12] + 1e-10 * np.eye(12)
    t0 = err.value.t
    np.linalg.cholesky(S[:t0])
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(S[t0])
    assert 5 < t0 < 60 and np.max(np.linalg.eigvalsh(S[t0 - 1])) > 1e6  # it had exploded


def test_synthetic_or_real_keeps_the_marginal_before_the_divergence_and_real_states_after():
    ctl, dyn = _diverging_problem()
    real = np.random.default_rng(2).standard_normal((60, 4, 12))
    S, diverged = gps.synthetic_or_real(ctl, dyn, real, 7, np.random.default_rng(3))
    with pytest.raises(gps.DivergingMarginalError) as err:
        gps.synthetic_states(ctl, dyn, 7, np.random.default_rng(3))
    t0 = err.value.t
    assert S.shape == (60, 7, 12) and diverged == 60 - t0 and np.all(np.isfinite(S))
    for t in range(t0, 60):  # every state from t0 on is one of that step's real states
        assert all(any(np.array_equal(s, r) for r in real[t]) for s in S[t])
    # before t0 the draws are p(x_t)'s: mu_t + L_t z with the generator's first normals
    mu, Sigma = forward(ctl, dyn)
    L = np.linalg.cholesky(Sigma[:t0, :12, :12] + 1e-10 * np.eye(12))
    z = np.random.default_rng(3).standard_normal((60, 7, 12))[:t0]
    np.testing.assert_allclose(S[:t0], mu[:t0, None, :12] + np.einsum("tij,tnj->tni", L, z), rtol=1e-12, atol=0)
    # a sound marginal: the same draws as synthetic_states from the same generator, nothing replaced
    stable, stable_dyn = _diverging_problem(radius=0.9)
    S2, d2 = gps.synthetic_or_real(stable, stable_dyn, real, 7, np.random.default_rng(3))
    np.testing.assert_array_equal(S2, gps.synthetic_states(stable, stable_dyn, 7, np.random.default_rng(3)))
    assert d2 == 0


def test_kl_update_under_diverging_dynamics_blames_them_not_epsilon():
    # Under an unstable fitted closed loop the KL, an expectation over p(x_t), is round-off at the
    # late steps even at eta = eta_max (where the update is the previous controller): the search
    # cannot meet any epsilon, and the error says why. The same problem with a stable loop is solved.
    from minigps.kl_update import kl_update
    from minigps.quadratic import QuadraticCost
    cost = QuadraticCost(np.tile(np.eye(15), (60, 1, 1)), np.zeros((60, 15)), np.zeros(60))
    ctl, dyn = _diverging_problem()
    with pytest.raises(ValueError, match=r"satisfies KL <= epsilon = 1: the state marginal p\(x_t\) diverges at "
                                         r"t=\d+ .*the fitted dynamics, not epsilon, are at fault"):
        kl_update(ctl, dyn, cost, 1.0)
    stable, stable_dyn = _diverging_problem(radius=0.9)
    _, info = kl_update(stable, stable_dyn, cost, 1.0)
    assert 0.9 <= info.kl <= 1.0
