"""Tests of minigps.cost (Section VI): exact derivatives, expansion, batching, funnel shape, input checks."""
import re
from types import SimpleNamespace

import numpy as np
import pytest

from minigps import cost as mc
from minigps.quadratic import QuadraticCost

T, dX, dU = 4, 11, 3
POINT = slice(6, 9)      # dP = 3
QDOT = np.array([2, 3, 4])
ENV = SimpleNamespace(T=T, dX=dX, dU=dU, index={"q": slice(0, 2), "qdot": slice(2, 5), "point_vel": slice(5, 6),
                                                "point_err": POINT, "prev_u": slice(9, 11)})
rng0 = np.random.default_rng(0)
TARGETS = 0.1 * rng0.standard_normal((T, 3))          # time-varying targets (waypoints)
WEIGHTS = np.array([0.5, 1.0, 1.0, 10.0])             # larger weight at the final step


def cases(alpha):
    """Each term alone, and their sum, as Cost objects."""
    terms = {
        "point": [mc.PointDistance(POINT, alpha=alpha)],
        "point_tv": [mc.PointDistance([8, 6, 7], TARGETS[:, [2, 0, 1]], WEIGHTS, w=0.7, v=1.3, alpha=alpha)],
        "velocity": [mc.QuadraticPenalty(QDOT, weight=[0.1, 0.2, 0.3])],
        "torque": [mc.QuadraticPenalty(slice(None), weight=0.05, on="u")],
        "spin": [mc.QuadraticPenalty(4, weight=np.linspace(1, 2, T)[:, None], target=np.full((T, 1), 2.0))],
        "waypoint": [mc.waypoint(POINT, TARGETS[2], 2, T, weight=3.0, w=0.5, alpha=alpha)],
        "wrist_spin": [mc.wrist_spin(slice(2, 5), np.linspace(-1.0, -2.0, T), weight=[0.0, 1.0, 2.0, 1.0], joint=2)],
    }
    terms["sum"] = [t for ts in terms.values() for t in ts]
    return {name: mc.Cost(ts, T, dX, dU) for name, ts in terms.items()}


def states(rng, alpha, near):
    """A random (x, u); near: put the point error at distance `near * sqrt(alpha)` from the targets."""
    x, u = rng.standard_normal((T, dX)), rng.standard_normal((T, dU))
    if near is not None:
        e = rng.standard_normal((T, 3))
        x[:, POINT] = TARGETS + near * np.sqrt(alpha) * e / np.linalg.norm(e, axis=1, keepdims=True)
    return x, u


def split(cost, z):
    return cost(z[..., :dX], z[..., dX:])


def full_derivatives(cost, x, u):
    l, l_x, l_u, l_xx, l_uu, l_ux = cost.derivatives(x, u)
    l_zz = np.block([[l_xx, np.swapaxes(l_ux, 1, 2)], [l_ux, l_uu]])
    return l, np.concatenate([l_x, l_u], -1), l_zz


@pytest.mark.parametrize("alpha", [1e-5, 1e-2])
@pytest.mark.parametrize("near", [None, 0.3, 1.0, 3.0])
def test_derivatives_match_central_differences(alpha, near):
    rng = np.random.default_rng(int(1e6 * alpha) + int(10 * (near or 0)))
    x, u = states(rng, alpha, near)
    z = np.concatenate([x, u], -1)
    dZ = dX + dU
    h = 1e-3 * np.sqrt(alpha)
    steps = h * np.eye(dZ)                                          # (dZ, dZ): one perturbation per entry
    for name, cost in cases(alpha).items():
        l, l_z, l_zz = full_derivatives(cost, x, u)
        np.testing.assert_allclose(l, cost(x, u), rtol=1e-12, err_msg=name)
        # gradient: (l(z + h e_i) - l(z - h e_i)) / 2h, all i and t at once (costs are separable in t)
        fd = (split(cost, z + steps[:, None]) - split(cost, z - steps[:, None])) / (2 * h)   # (dZ, T)
        np.testing.assert_allclose(l_z, fd.T, rtol=1e-5, atol=1e-6, err_msg=name)
        # Hessian: central differences of the exact gradient
        cols = [(full_derivatives(cost, (z + s)[:, :dX], (z + s)[:, dX:])[1]
                 - full_derivatives(cost, (z - s)[:, :dX], (z - s)[:, dX:])[1]) / (2 * h) for s in steps]
        fd_H = np.stack(cols, -1)                                   # (T, dZ, dZ)
        scale = 1 + np.abs(l_zz).max()
        np.testing.assert_allclose(l_zz, fd_H, rtol=1e-5, atol=1e-6 * scale, err_msg=name)
        np.testing.assert_allclose(l_zz, np.swapaxes(l_zz, 1, 2), err_msg=name)


def test_point_hessian_is_the_exact_formula():
    # one point, one coordinate: l = r(e^2), d2l/de2 = 2 r_1 + 4 e^2 r_2 (no factor dropped)
    w, v, alpha, e = 1.0, 1.0, 1e-5, 0.01
    cost = mc.Cost([mc.PointDistance(0, w=w, v=v, alpha=alpha)], 1, 1, 1)
    H = cost.derivatives([[e]], [[0.0]])[3][0, 0, 0]
    s = e**2 + alpha
    assert H == pytest.approx(2 * w + 2 * v / s - 4 * e**2 * v / s**2, rel=1e-12)
    assert H < 0                                                     # beyond the floor: concave


def test_batch_evaluation_equals_per_sample():
    cost = cases(1e-5)["sum"]
    rng = np.random.default_rng(1)
    X, U = rng.standard_normal((2, 3, T, dX)), rng.standard_normal((2, 3, T, dU))
    L = cost(X, U)
    assert L.shape == (2, 3, T)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(L[i, j], cost(X[i, j], U[i, j]), rtol=1e-14)
            np.testing.assert_allclose(L[i, j], cost.derivatives(X[i, j], U[i, j])[0], rtol=1e-14)


def test_expand_is_exact_on_a_quadratic_cost():
    cost = mc.Cost(cases(1e-5)["velocity"].terms + cases(1e-5)["torque"].terms + cases(1e-5)["spin"].terms, T, dX, dU)
    rng = np.random.default_rng(2)
    X, U = rng.standard_normal((3, T, dX)), rng.standard_normal((3, T, dU))
    Q = mc.expand(cost, X, U)
    assert isinstance(Q, QuadraticCost) and Q.C.shape == (T, dX + dU, dX + dU)
    Z = rng.standard_normal((5, T, dX + dU))
    np.testing.assert_allclose(Q(Z), split(cost, Z), rtol=1e-10, atol=1e-12)


def test_expand_is_the_taylor_expansion():
    cost = mc.manipulation_cost(ENV, target=TARGETS, weights=WEIGHTS, alpha=1e-3,
                                extra=[mc.QuadraticPenalty(4, weight=0.5, target=2.0)])
    rng = np.random.default_rng(3)
    X, U = rng.standard_normal((2, T, dX)), rng.standard_normal((2, T, dU))
    # N = 1: value, gradient and Hessian at the expansion point
    Q = mc.expand(cost, X[:1], U[:1])
    z = np.concatenate([X[0], U[0]], -1)
    l, l_z, l_zz = full_derivatives(cost, X[0], U[0])
    np.testing.assert_allclose(Q(z), l, rtol=1e-10)
    np.testing.assert_allclose(np.einsum("tij,tj->ti", Q.C, z) + Q.c, l_z, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(Q.C, l_zz, rtol=1e-12)
    # N = 2: the mean of the two Taylor models, anywhere
    Zs = np.concatenate([X, U], -1)
    Q2 = mc.expand(cost, X, U)
    y = rng.standard_normal((T, dX + dU))
    taylor = []
    for zn in Zs:
        l, l_z, l_zz = full_derivatives(cost, zn[:, :dX], zn[:, dX:])
        dz = y - zn
        taylor.append(l + np.einsum("ti,ti->t", l_z, dz) + 0.5 * np.einsum("ti,tij,tj->t", dz, l_zz, dz))
    np.testing.assert_allclose(Q2(y), np.mean(taylor, 0), rtol=1e-9, atol=1e-9)


def test_manipulation_cost_terms():
    cost = mc.manipulation_cost(ENV, velocity_weight=0.2, torque_weight=[1.0, 2.0, 3.0])
    x, u = np.zeros((T, dX)), np.ones((T, dU))
    x[:, POINT] = [0.3, 0.4, 0.0]                                    # d = 0.5
    x[:, 2] = 1.0
    expected = 0.25 + np.log(0.25 + 1e-5) + 0.5 * 0.2 * 1.0 + 0.5 * 6.0
    np.testing.assert_allclose(cost(x, u), np.full(T, expected), rtol=1e-12)


def test_waypoint_and_wrist_spin_terms():
    """The waypoint pays r(d) at its one step and nothing elsewhere; the spin term is the wrist's
    squared velocity error (closed forms)."""
    x, u = np.zeros((T, dX)), np.zeros((T, dU))
    x[:, POINT] = [0.3, 0.4, 0.0]
    way = mc.Cost([mc.waypoint(POINT, [0.0, 0.4, 0.0], 1, T, weight=2.0, v=0.5)], T, dX, dU)
    np.testing.assert_allclose(way(x, u), [0.0, 2.0 * (0.09 + 0.5 * np.log(0.09 + 1e-5)), 0.0, 0.0], rtol=1e-12)
    x[:, 4] = [0.0, -1.0, -3.0, 5.0]
    spin = mc.Cost([mc.wrist_spin(ENV.index["qdot"], -2.0, weight=[1.0, 1.0, 2.0, 0.0], joint=2)], T, dX, dU)
    np.testing.assert_allclose(spin(x, u), [2.0, 0.5, 1.0, 0.0], rtol=1e-12)
    l, l_x, _, l_xx, _, _ = spin.derivatives(x, u)
    np.testing.assert_allclose(l_x[:, 4], [2.0, 1.0, -2.0, 0.0])
    np.testing.assert_allclose(l_xx[:, 4, 4], [1.0, 1.0, 2.0, 0.0])


def test_penalty_and_funnel_shape():
    for alpha in [1e-5, 1e-3]:
        r, r1, r2 = mc.penalty(0.0, w=1.0, v=2.0, alpha=alpha)
        assert r == pytest.approx(2.0 * np.log(alpha))               # r(0) = v log(alpha): the floor
        assert r1 == pytest.approx(1 + 2 / alpha) and r2 == pytest.approx(-2 / alpha**2)
    d = np.linspace(0, 1, 2001)
    alphas = [1e-5, 1e-3, 1e-1]
    R, R_dd = mc.funnel(d, alphas)
    assert R.shape == R_dd.shape == (3, d.size)
    assert np.all(np.diff(R, axis=1) > 0)                            # r grows with d
    assert R[0, 0] < R[1, 0] < R[2, 0]                               # smaller alpha: deeper funnel
    for row, alpha in zip(R_dd, alphas):
        assert row[0] > 0                                            # convex floor at d = 0
    for alpha in [1e-5, 1e-3]:                                       # concave just beyond the floor
        dd = np.array([2.0, 5.0]) * np.sqrt(alpha)
        assert np.all(mc.funnel(dd, [alpha])[1] < 0)
    assert mc.funnel([3.0], [1e-5])[1][0, 0] > 0                     # far away the w d^2 term wins
    # curvature matches central differences of r(d)
    h = 1e-6
    dd = np.array([1e-3, 5e-3, 0.02, 0.3])
    fd = (mc.funnel(dd + h, [1e-5])[0] - 2 * mc.funnel(dd, [1e-5])[0] + mc.funnel(dd - h, [1e-5])[0]) / h**2
    np.testing.assert_allclose(mc.funnel(dd, [1e-5])[1], fd, rtol=1e-3)


@pytest.mark.parametrize("call, name", [
    (lambda: mc.penalty(1.0, alpha=-1e-5), "alpha"),
    (lambda: mc.penalty(1.0, alpha=0.0), "alpha"),
    (lambda: mc.penalty(1.0, w=-1.0), "w"),
    (lambda: mc.penalty(1.0, v=np.nan), "v"),
    (lambda: mc.penalty([1.0, np.nan]), "d2"),
    (lambda: mc.penalty(-1.0), "d2"),
    (lambda: mc.funnel([[0.1]]), "d"),
    (lambda: mc.PointDistance(POINT, v=-1.0), "v"),
    (lambda: mc.PointDistance(POINT, weights=[1.0, -1.0, 1.0, 1.0]), "weights"),
    (lambda: mc.PointDistance(POINT, target=[np.inf, 0, 0]), "target"),
    (lambda: mc.QuadraticPenalty(QDOT, weight=-1.0), "weight"),
    (lambda: mc.QuadraticPenalty(QDOT, on="z"), "on"),
    (lambda: mc.waypoint(POINT, [0.0, 0.0, 0.0], T, T), "step"),
    (lambda: mc.waypoint(POINT, [0.0, 0.0, 0.0], 1, T, weight=-1.0), "weight"),
    (lambda: mc.waypoint(POINT, [[0.0, 0.0, 0.0]], 1, T), "positions"),
    (lambda: mc.wrist_spin(QDOT, 1.0), "qdot_idx"),
    (lambda: mc.wrist_spin(slice(2, 5), 1.0, joint=3), "joint"),
    (lambda: mc.wrist_spin(slice(2, 5), 1.0, weight=-1.0, joint=2), "weight"),
    (lambda: mc.Cost([mc.wrist_spin(slice(2, 5), np.ones(T + 1), joint=2)], T, dX, dU), "target"),
    (lambda: mc.Cost([mc.PointDistance(slice(9, 12))], T, dX, dU), "terms[0].idx"),
    (lambda: mc.Cost([mc.PointDistance([0, 20])], T, dX, dU), "terms[0].idx"),
    (lambda: mc.Cost([mc.QuadraticPenalty(QDOT), mc.QuadraticPenalty([0, 0], on="u")], T, dX, dU), "terms[1].idx"),
    (lambda: mc.Cost([mc.PointDistance(POINT, target=np.zeros((T, 2)))], T, dX, dU), "target"),
    (lambda: mc.Cost([mc.PointDistance(POINT, weights=np.ones(T + 1))], T, dX, dU), "weights"),
    (lambda: mc.Cost([mc.QuadraticPenalty(QDOT, weight=np.ones(T))], T, dX, dU), "weight"),
    (lambda: mc.Cost([], 0, dX, dU), "T"),
    (lambda: cases(1e-5)["sum"](np.zeros((T, dX + 1)), np.zeros((T, dU))), "X"),
    (lambda: cases(1e-5)["sum"](np.zeros((2, T, dX)), np.zeros((3, T, dU))), "X and U"),
    (lambda: cases(1e-5)["sum"].derivatives(np.zeros((T, dX)), np.full((T, dU), np.nan)), "u"),
    (lambda: cases(1e-5)["sum"].derivatives(np.zeros((1, T, dX)), np.zeros((1, T, dU))), "x"),
    (lambda: mc.expand(cases(1e-5)["sum"], np.zeros((2, T, dX)), np.zeros((1, T, dU))), "X and U"),
    (lambda: mc.expand(cases(1e-5)["sum"], np.zeros((T, dX)), np.zeros((T, dU))), "X"),
])
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match="^" + re.escape(name) + r"\b"):
        call()


def test_array_alpha_is_rejected_with_its_name():
    with pytest.raises(ValueError, match="alpha must be a finite number > 0 \\(a scalar\\)"):
        mc.penalty(np.ones(3), alpha=np.array([1e-5, 1e-4])[:, None])
