"""A careless user's sweep: bad input to the public functions of minigps and minigps_worlds must
raise a clear error (the right type, and a message that names the argument), never a NumPy
broadcasting error, an IndexError, a NaN that surfaces later or a crash of the process.

Each case is (id, call, error type, the name the message must contain). The cases the issue names
(issue 8, "No unclear or silent failure") are marked with a comment; the rest are the same kind of
mistake elsewhere. Below the sweep, the properties that the fixes promise (the KL bound kept once a
feasible pass is seen, a constant network input that cannot move the output, a world that does not
abort the process) are tested directly.
"""
import re
import subprocess
import sys
from functools import cache

import numpy as np
import pytest

from minigps import adaptive, cost as costs, kl_update as klu, lqr, marginals, mlp, validate
from minigps.linear_gaussian import LinearGaussianController as Ctrl, LinearGaussianDynamics as Dyn
from minigps.quadratic import QuadraticCost
from minigps_worlds import KinematicBaseline, PegInSlot, RingOnPost, filmstrip, rollout
from minigps_worlds.draw import draw
from problems import point_mass, random_controller, random_cost, random_dynamics

T, DX, DU = 6, 3, 2
NAN = np.nan


@cache
def lq():
    """A small problem (dynamics, cost, controller) and its marginals."""
    rng = np.random.default_rng(0)
    d, c, p = random_dynamics(rng, T, DX, DU), random_cost(rng, T, DX, DU), random_controller(rng, T, DX, DU)
    return d, c, p, marginals.forward(p, d)


def dyn():
    return lq()[0]


def qc():
    return lq()[1]


def ctrl():
    return lq()[2]


def eye_stack(n, scale=1.0):
    return np.broadcast_to(scale * np.eye(n), (T, n, n)).copy()


def asymmetric(n, t=None):
    S = eye_stack(n) if t is not None else np.eye(n)
    M = S[t] if t is not None else S
    M[0, 1] = 0.3
    return S


def controller_with(**kw):
    p = ctrl()
    args = dict(K=p.K, k=p.k, C=p.C)
    args.update(kw)
    return Ctrl(**args)


def dynamics_with(**kw):
    d = dyn()
    args = dict(F=d.F, f=d.f, noise=d.noise, mu0=d.mu0, Sigma0=d.Sigma0)
    args.update(kw)
    return Dyn(**args)


def concave_in_u():
    """A cost with no convex direction in u, beyond what any eta <= eta_max can repair."""
    C = np.zeros((20, 6, 6))
    C[:, 4:, 4:] = -1e20 * np.eye(2)
    return QuadraticCost(C, np.zeros((20, 6)), np.zeros(20))


def corrupted_copy(p):
    """p with a wrong cached log-determinant: KL(p || copy) = -2.5 per step, a sign error's signature."""
    q = Ctrl(p.K, p.k, p.C)
    q.__dict__["logdet_C"] = p.logdet_C - 5.0  # the cache of a cached_property
    return q


@cache
def net_and_data():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1.5, 1.5, (100, 3))
    U = np.column_stack([np.sin(X[:, 0]), X[:, 1] * X[:, 2]])
    return mlp.init(3, 2, np.random.default_rng(3), hidden=(8, 8), X=X, U=U), X, U


def net():
    return net_and_data()[0]


def XU():
    return net_and_data()[1:]


def cache_of():
    n, (X, _) = net(), XU()
    return mlp.forward_cache(n, X)[1]


def small_cost():
    return costs.Cost([costs.QuadraticPenalty(slice(None), 1.0)], T, DX, DU)


@cache
def _peg():
    return PegInSlot()


def peg():
    """A PegInSlot that has been reset (the world is shared: cases only read it or fail early)."""
    env = _peg()
    env.reset(0, np.random.default_rng(0))
    return env


def nan_body_step():
    env = PegInSlot()
    env.reset(0, np.random.default_rng(0))
    env._sim()[1].angular_velocity = NAN  # a simulation gone bad (the test reaches in to make one)
    env.step(np.zeros(env.dU))


def a_frame():
    return [peg().frame()]


CASES = [
    # ---- minigps.validate: one check per kind, shared by every module
    ("count-bool", lambda: validate.count("n", True), ValueError, "n"),
    ("count-str", lambda: validate.count("n", "3"), ValueError, "n"),
    ("count-fraction", lambda: validate.count("n", 2.5), ValueError, "n"),
    ("count-below-minimum", lambda: validate.count("n", 0, 1), ValueError, "n"),
    ("symmetric", lambda: validate.symmetric("S", [[1.0, 2.0], [0.0, 1.0]]), ValueError, "S"),
    ("psd-negative-definite", lambda: validate.psd("S", -np.eye(2)), ValueError, "S"),
    ("psd-indefinite", lambda: validate.psd("S", [[1.0, 2.0], [2.0, 1.0]]), ValueError, "S"),
    ("array-of-text", lambda: validate.array("x", "abc"), ValueError, "x"),
    ("positive-text", lambda: validate.positive("epsilon", "abc"), ValueError, "epsilon"),
    ("rng-seed", lambda: validate.rng("rng", 0), TypeError, "rng"),

    # ---- linear_gaussian
    ("controller-T0", lambda: Ctrl(np.zeros((0, 2, 3)), np.zeros((0, 2)), np.zeros((0, 2, 2))),
     ValueError, "K"),  # issue
    ("controller-dU0", lambda: Ctrl(np.zeros((4, 0, 3)), np.zeros((4, 0)), np.zeros((4, 0, 0))),
     ValueError, "K"),  # issue
    ("controller-dX0", lambda: Ctrl(np.zeros((4, 2, 0)), np.zeros((4, 2)), eye_stack(2)[:4]), ValueError, "K"),
    ("controller-C-asymmetric", lambda: controller_with(C=asymmetric(DU, t=2)), ValueError, "C"),  # issue
    ("controller-C-not-PD", lambda: controller_with(C=eye_stack(DU, -1.0)), ValueError, "C"),
    ("controller-k-shape", lambda: controller_with(k=np.zeros((T, DU + 1))), ValueError, "k"),
    ("controller-K-NaN", lambda: controller_with(K=np.full((T, DU, DX), NAN)), ValueError, "K"),
    ("act-NaN-state", lambda: ctrl().act(0, [NAN, 0.0, 0.0], np.random.default_rng(0)), ValueError, "x"),  # issue
    ("act-state-shape", lambda: ctrl().act(0, np.zeros(DX + 1), np.random.default_rng(0)), ValueError, "x"),
    ("act-t-beyond-T", lambda: ctrl().act(T, np.zeros(DX), np.random.default_rng(0)), ValueError, "t"),
    ("act-t-fraction", lambda: ctrl().act(1.5, np.zeros(DX), np.random.default_rng(0)), ValueError, "t"),
    ("act-no-rng", lambda: ctrl().act(0, np.zeros(DX), None), TypeError, "rng"),
    ("mean-batch-width", lambda: ctrl().mean(0, np.zeros((4, DX + 2))), ValueError, "x"),
    ("constant-T0", lambda: Ctrl.constant(0, np.zeros((2, 3)), np.zeros(2), np.eye(2)), ValueError, "T"),
    ("noise-asymmetric", lambda: dynamics_with(noise=asymmetric(DX, t=1)[:T - 1]), ValueError, "noise"),  # issue
    ("noise-negative-definite", lambda: dynamics_with(noise=-eye_stack(DX)[:T - 1]), ValueError, "noise"),
    ("Sigma0-negative", lambda: dynamics_with(Sigma0=-np.eye(DX)), ValueError, "Sigma0"),
    ("dynamics-dU0", lambda: dynamics_with(F=dyn().F[:, :, :DX]), ValueError, "F"),
    ("mu0-shape", lambda: dynamics_with(mu0=np.zeros(DX + 1)), ValueError, "mu0"),
    ("dynamics-step-NaN-state", lambda: dyn().step(0, np.full(DX, NAN), np.zeros(DU)), ValueError, "x"),  # issue
    ("dynamics-step-u-shape", lambda: dyn().step(0, np.zeros(DX), np.zeros(DU + 1)), ValueError, "u"),
    ("dynamics-step-t-beyond", lambda: dyn().step(T - 1, np.zeros(DX), np.zeros(DU)), ValueError, "t"),
    ("time-invariant-A-not-square", lambda: Dyn.time_invariant(5, np.zeros((3, 4)), np.zeros((3, 1))),
     ValueError, "A"),  # issue
    ("time-invariant-B-rows", lambda: Dyn.time_invariant(5, np.eye(3), np.zeros((2, 1))), ValueError, "B"),
    ("time-invariant-dU0", lambda: Dyn.time_invariant(5, np.eye(3), np.zeros((3, 0))), ValueError, "B"),
    ("time-invariant-T0", lambda: Dyn.time_invariant(0, np.eye(3), np.zeros((3, 1))), ValueError, "T"),
    ("time-invariant-c-shape", lambda: Dyn.time_invariant(5, np.eye(3), np.ones((3, 1)), c=np.zeros(2)),
     ValueError, "c"),

    # ---- quadratic
    ("quadratic-C-asymmetric", lambda: QuadraticCost(asymmetric(DX + DU, t=0), np.zeros((T, DX + DU)), np.zeros(T)),
     ValueError, "C"),  # issue
    ("quadratic-C-NaN", lambda: QuadraticCost(eye_stack(4, NAN), np.zeros((T, 4)), np.zeros(T)), ValueError, "C"),
    ("quadratic-c-shape", lambda: QuadraticCost(eye_stack(4), np.zeros((T, 5)), np.zeros(T)), ValueError, "c"),
    ("quadratic-T0", lambda: QuadraticCost(np.zeros((0, 4, 4)), np.zeros((0, 4)), np.zeros(0)), ValueError, "C"),
    ("quadratic-scale-NaN", lambda: qc() * NAN, ValueError, "scale"),
    ("quadratic-divide-by-0", lambda: qc() / 0, ValueError, "scale"),
    ("expansion-l_zz-shape",
     lambda: QuadraticCost.from_expansion(np.zeros((T, 4)), np.zeros(T), np.zeros((T, 4)), np.zeros((T, 4, 3))),
     ValueError, "l_zz"),
    ("average-empty", lambda: QuadraticCost.average([]), ValueError, "costs"),

    # ---- lqr
    ("backward-cost-type", lambda: lqr.backward(dyn(), "cost"), TypeError, "cost"),
    ("backward-dynamics-type", lambda: lqr.backward(None, qc()), TypeError, "dynamics"),
    ("backward-cost-shape", lambda: lqr.backward(dyn(), random_cost(np.random.default_rng(0), T + 1, DX, DU)),
     ValueError, "cost"),
    ("backward-temperature-0", lambda: lqr.backward(dyn(), qc(), temperature=0.0), ValueError, "temperature"),
    ("backward-temperature-NaN", lambda: lqr.backward(dyn(), qc(), temperature=np.full(T, NAN)),
     ValueError, "temperature"),
    ("backward-concave", lambda: lqr.backward(point_mass(T=20), concave_in_u()), ValueError, "cost"),

    # ---- marginals
    ("forward-mismatch", lambda: marginals.forward(random_controller(np.random.default_rng(0), T + 1, DX, DU), dyn()),
     ValueError, "controller"),
    ("forward-swapped", lambda: marginals.forward(dyn(), ctrl()), TypeError, "controller"),
    ("expected-cost-NaN-mean", lambda: marginals.expected_cost(np.full((T, DX + DU), NAN), lq()[3][1], qc()),
     ValueError, "mu"),  # issue
    ("expected-cost-negative-Sigma", lambda: marginals.expected_cost(lq()[3][0], -lq()[3][1], qc()),
     ValueError, "Sigma"),  # issue
    ("expected-cost-asymmetric-Sigma", lambda: marginals.expected_cost(lq()[3][0], asymmetric(DX + DU, t=3), qc()),
     ValueError, "Sigma"),
    ("expected-cost-mu-shape", lambda: marginals.expected_cost(lq()[3][0][:, :DX], lq()[3][1], qc()), ValueError, "mu"),
    ("expected-cost-type", lambda: marginals.expected_cost(*lq()[3], "cost"), TypeError, "cost"),
    ("kl-clearly-negative", lambda: marginals.kl_divergence(ctrl(), corrupted_copy(ctrl()), dyn()),
     ValueError, "old"),  # issue
    ("kl-old-mismatch",
     lambda: marginals.kl_divergence(ctrl(), random_controller(np.random.default_rng(0), T, DX + 1, DU), dyn()),
     ValueError, "old"),

    # ---- kl_update
    ("kl-update-small-max-passes", lambda: klu.kl_update(ctrl(), dyn(), qc(), 1e-6, max_passes=2),
     ValueError, "max_passes"),  # issue
    ("kl-update-max-passes-0", lambda: klu.kl_update(ctrl(), dyn(), qc(), 1.0, max_passes=0), ValueError, "max_passes"),
    ("kl-update-eta-range", lambda: klu.kl_update(ctrl(), dyn(), qc(), 1.0, eta_min=10.0, eta_max=1.0),
     ValueError, "eta_min"),  # issue
    ("kl-update-not-convex",
     lambda: klu.kl_update(Ctrl.constant(20, np.zeros((2, 4)), np.zeros(2), np.eye(2)), point_mass(T=20),
                           concave_in_u(), 1.0),
     ValueError, "cost is not convex"),  # issue
    ("kl-update-prev-mismatch",
     lambda: klu.kl_update(random_controller(np.random.default_rng(0), T + 2, DX, DU), dyn(), qc(), 1.0),
     ValueError, "prev"),  # issue
    ("kl-update-dynamics-type", lambda: klu.kl_update(ctrl(), "dynamics", qc(), 1.0), TypeError, "dynamics"),  # issue
    ("kl-update-cost-shape",
     lambda: klu.kl_update(ctrl(), dyn(), random_cost(np.random.default_rng(0), T, DX + 1, DU), 1.0),
     ValueError, "cost"),  # issue
    ("kl-update-cost-type", lambda: klu.kl_update(ctrl(), dyn(), small_cost(), 1.0), TypeError, "cost"),
    ("kl-update-tol-1", lambda: klu.kl_update(ctrl(), dyn(), qc(), 1.0, tol=1.0), ValueError, "tol"),
    ("kl-update-nu-shape", lambda: klu.kl_update(ctrl(), dyn(), qc(), 1.0, nu=np.ones(T + 1)), ValueError, "nu"),
    ("kl-update-eta-negative", lambda: klu.kl_update(ctrl(), dyn(), qc(), 1.0, eta=-1.0), ValueError, "eta"),

    # ---- cost
    ("cost-T0", lambda: costs.Cost([], 0, DX, DU), ValueError, "T"),
    ("cost-T-fraction", lambda: costs.Cost([], 2.5, DX, DU), ValueError, "T"),
    ("cost-dX-bool", lambda: costs.Cost([], T, True, DU), ValueError, "dX"),
    ("cost-dU-text", lambda: costs.Cost([], T, DX, "2"), ValueError, "dU"),
    ("point-distance-alpha-0", lambda: costs.PointDistance(slice(0, 2), alpha=0.0), ValueError, "alpha"),
    ("point-distance-weights", lambda: costs.PointDistance(slice(0, 2), weights=-1.0), ValueError, "weights"),
    ("penalty-on", lambda: costs.QuadraticPenalty(slice(None), on="z"), ValueError, "on"),
    ("cost-term-index", lambda: costs.Cost([costs.QuadraticPenalty(slice(0, 9))], T, DX, DU),
     ValueError, "terms[0].idx"),
    ("cost-NaN-X", lambda: small_cost()(np.full((T, DX), NAN), np.zeros((T, DU))), ValueError, "X"),
    ("cost-derivatives-shape", lambda: small_cost().derivatives(np.zeros((T, DX + 1)), np.zeros((T, DU))),
     ValueError, "x"),
    ("expand-no-samples", lambda: costs.expand(small_cost(), np.zeros((0, T, DX)), np.zeros((0, T, DU))),
     ValueError, "X"),
    ("expand-not-a-cost", lambda: costs.expand(qc(), np.zeros((1, T, DX)), np.zeros((1, T, DU))), TypeError, "cost"),
    ("penalty-negative-d2", lambda: costs.penalty(-1.0), ValueError, "d2"),

    # ---- adaptive
    ("sample-count-bool", lambda: adaptive.new_sample_count(True, 1.0, [1.0, 2.0], 1, 5), ValueError, "n"),
    ("sample-count-text", lambda: adaptive.new_sample_count("3", 1.0, [1.0, 2.0], 1, 5), ValueError, "n"),
    ("sample-count-range", lambda: adaptive.new_sample_count(3, 1.0, [1.0, 2.0], 6, 5), ValueError, "n_min"),
    ("new-epsilon-range", lambda: adaptive.new_epsilon(1.0, 3.0, 2.0, 2.5, 10.0, 1.0), ValueError, "eps_min"),
    ("step-size-text-cost", lambda: adaptive.step_size_factor("abc", 2.0, 2.5), ValueError, "cost_prev_prev"),
    ("sample-count-change-text-std", lambda: adaptive.sample_count_change(1.0, 2.0, "wide"), ValueError, "mc_std"),
    ("step-size-min-factor", lambda: adaptive.step_size_factor(3.0, 2.0, 2.5, min_factor=2.0),
     ValueError, "min_factor"),

    # ---- mlp
    ("train-huge-lr", lambda: mlp.train(net(), *XU(), iterations=50, rng=np.random.default_rng(0), lr=1e3),
     FloatingPointError, "lr"),  # issue
    ("init-dIn-0", lambda: mlp.init(0, 2, np.random.default_rng(0)), ValueError, "dIn"),
    ("init-hidden-fraction", lambda: mlp.init(3, 2, np.random.default_rng(0), hidden=(40, 2.5)),
     ValueError, "hidden[1]"),
    ("init-dOut-bool", lambda: mlp.init(3, True, np.random.default_rng(0)), ValueError, "dOut"),
    ("backward-bad-cache", lambda: mlp.backward(net(), ([XU()[0]], []), np.zeros((100, 2))), ValueError, "cache"),
    ("backward-dY-shape", lambda: mlp.backward(net(), cache_of(), np.zeros((100, 3))), ValueError, "dY"),
    ("mlp-forward-width", lambda: mlp.forward(net(), np.zeros((5, 4))), ValueError, "X"),
    ("mlp-forward-NaN", lambda: mlp.forward(net(), [NAN, 0.0, 0.0]), ValueError, "X"),
    ("mlp-loss-negative-W", lambda: mlp.loss(net(), *XU(), W=-np.ones(100)), ValueError, "W"),
    ("mlp-train-iterations", lambda: mlp.train(net(), *XU(), iterations=-1, rng=np.random.default_rng(0)),
     ValueError, "iterations"),
    ("mlp-train-batch", lambda: mlp.train(net(), *XU(), batch_size=0, rng=np.random.default_rng(0)),
     ValueError, "batch_size"),
    ("mlp-network-x_std", lambda: mlp.Network(net().params, net().x_mean, np.zeros(3)), ValueError, "x_std"),
    ("mlp-rewhiten-width", lambda: mlp.rewhiten(net(), np.zeros((5, 2))), ValueError, "X"),
    ("mlp-whitening-empty", lambda: mlp.whitening(np.zeros((0, 3))), ValueError, "X"),

    # ---- minigps_worlds (PegInSlot(iterations=0) and -1: see the subprocess test below)
    ("world-iterations-fraction", lambda: PegInSlot(iterations=2.5), ValueError, "iterations"),  # issue
    ("world-T1", lambda: PegInSlot(T=1), ValueError, "T"),
    ("world-substeps-None", lambda: PegInSlot(substeps=None), ValueError, "substeps"),
    ("world-wall-width-0", lambda: PegInSlot(wall_width=0.0), ValueError, "wall_width"),  # issue: degenerate shape
    ("world-peg-width-in-cm", lambda: PegInSlot(peg_width=2.0), ValueError, "peg_width"),
    ("world-peg-vanishing", lambda: PegInSlot(peg_width=1e-200, peg_length=1e-200), ValueError, "peg_width"),  # issue
    ("world-ring-leg-negative", lambda: RingOnPost(leg_thickness=-0.01), ValueError, "leg_thickness"),
    ("world-chamfer-angle-text", lambda: PegInSlot(chamfer_angle="45"), ValueError, "chamfer_angle"),
    ("world-step-before-reset", lambda: PegInSlot().step(np.zeros(3)), RuntimeError, "reset"),
    ("world-step-NaN-torque", lambda: peg().step([NAN, 0.0, 0.0]), ValueError, "u"),  # issue
    ("world-step-sim-diverged", nan_body_step, FloatingPointError, "step"),  # issue: NaN state from step
    ("world-set-state-NaN", lambda: peg().set_joint_state([NAN, 0.0, 0.0], np.zeros(3)), ValueError, "q"),
    ("world-set-state-shape", lambda: peg().set_joint_state(np.zeros(3), np.zeros(2)), ValueError, "qdot"),
    ("world-set-state-before-reset", lambda: PegInSlot().set_joint_state(np.zeros(3), np.zeros(3)),
     RuntimeError, "reset"),
    ("world-condition-float", lambda: peg().reset(1.0, np.random.default_rng(0)), ValueError, "condition"),
    ("world-target-points-offset", lambda: peg().target_points(0, offset=(NAN, 0.0)), ValueError, "offset"),
    ("world-sample-offset-rng", lambda: PegInSlot(perturbation=0.01).sample_offset(None), TypeError, "rng"),
    ("world-p-star-before-reset", lambda: PegInSlot().p_star, RuntimeError, "reset"),
    ("world-joint-state-before-reset", lambda: PegInSlot().joint_state(), RuntimeError, "reset"),
    ("world-point-error-NaN", lambda: peg().actual_point_error(np.full(peg().dX, NAN)), ValueError, "x"),
    ("arm-frames-NaN", lambda: peg().arm.frames([NAN, 0.0, 0.0]), ValueError, "q"),
    ("arm-ik-NaN-angle", lambda: peg().arm.ik((0.4, -0.1), NAN), ValueError, "angle"),
    ("arm-ik-local-shape", lambda: peg().arm.ik((0.4, -0.1), 0.0, local=(0.0, 0.0, 0.0)), ValueError, "local"),
    ("baseline-tilt-NaN", lambda: KinematicBaseline(peg(), 0, tilt=NAN), ValueError, "tilt"),
    ("baseline-act-t-negative", lambda: KinematicBaseline(peg(), 0).act(-1, np.zeros(peg().dX)), ValueError, "t"),
    ("baseline-act-NaN-state", lambda: KinematicBaseline(peg(), 0).act(0, np.full(peg().dX, NAN)),
     ValueError, "x"),  # issue
    ("rollout-rng", lambda: rollout(peg(), KinematicBaseline(peg(), 0), 0, 0), TypeError, "rng"),
    ("filmstrip-n-0", lambda: filmstrip(a_frame(), n=0), ValueError, "n"),
    ("filmstrip-indices", lambda: filmstrip(a_frame(), indices=[3]), ValueError, "indices"),
    ("draw-NaN-state", lambda: draw(np.full(peg().dX, NAN), env=peg()), ValueError, "x"),
]


def test_the_sweep_is_large_and_its_ids_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 60


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_a_clear_error(case):
    _, call, error, name = case
    with pytest.raises(error) as info, np.errstate(all="ignore"):
        call()
    assert names(name, str(info.value)), f"the message does not name {name!r}: {info.value}"


def names(name, message):
    """True if ``name`` occurs in ``message`` as a word of its own (so "u" is not found in "Input")."""
    return re.search(rf"(?<![\w.]){re.escape(name)}(?!\w)", message) is not None


@pytest.mark.parametrize("kwargs", ["iterations=0", "iterations=-1"])
@pytest.mark.parametrize("world", ["PegInSlot", "RingOnPost"])
def test_solver_iterations_are_checked_before_chipmunk_sees_them(world, kwargs):
    """Chipmunk asserts iterations > 0 and aborts the whole process (a notebook's kernel dies)."""
    code = (f"from minigps_worlds import {world}\n"
            f"try:\n    {world}({kwargs})\nexcept ValueError as e:\n    print('ValueError', e)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-500:]
    assert out.stdout.startswith("ValueError iterations")


# ---- the properties behind the fixes

def test_kl_update_keeps_the_bound_once_a_feasible_pass_in_the_band_is_seen():
    """Over random problems, cold and warm: whenever the search met a pass with KL in
    [(1 - tol) eps, eps], the returned KL is at most eps (to rounding); and it always is
    within the band, so the bound holds in every run here."""
    seen = 0
    for seed in range(25):
        rng = np.random.default_rng([8, seed])
        Tn, dX, dU = int(rng.integers(5, 40)), int(rng.integers(2, 7)), int(rng.integers(1, 4))
        d, c, p = random_dynamics(rng, Tn, dX, dU), random_cost(rng, Tn, dX, dU), random_controller(rng, Tn, dX, dU)
        eta = 1.0
        for eps in (0.1, 1.0, 0.2 * Tn, 0.05 * Tn):
            p_new, info = klu.kl_update(p, d, c, eps, eta=eta)
            kl = marginals.kl_divergence(p_new, p, d).sum()
            if any(0.9 * eps <= k <= eps for _, k in info.trace):
                seen += 1
                assert kl <= eps * (1 + 1e-9)
            assert 0.9 * eps * (1 - 1e-9) <= kl <= eps * (1 + 1e-9) and info.converged
            p, eta = p_new, info.eta
    assert seen == 100


def test_kl_divergence_clamps_only_rounding():
    """Identical controllers, even with badly conditioned covariances, give exactly 0 (the
    rounding-level negatives are clamped); a wrong log-determinant raises (the sweep)."""
    rng = np.random.default_rng(4)
    d = random_dynamics(rng, T, DX, DU)
    Q, _ = np.linalg.qr(rng.standard_normal((DU, DU)))
    for cond in (1.0, 1e6, 1e10):
        C = Q @ np.diag([1e-3, 1e-3 * cond]) @ Q.T
        p = Ctrl(rng.standard_normal((T, DU, DX)), rng.standard_normal((T, DU)), np.broadcast_to(C, (T, DU, DU)))
        kl = marginals.kl_divergence(p, p, d)
        assert np.all(kl >= 0.0) and kl.max() < 1e-9


def test_a_constant_network_input_cannot_move_the_output():
    """Before: a column constant in the training data kept random first-layer weights and was
    whitened with std 1e-3, so +0.01 on it moved the trained output by several units."""
    rng = np.random.default_rng(5)
    X = rng.uniform(-1.5, 1.5, (400, 2))
    U = np.column_stack([np.sin(X[:, 0]), X[:, 0] * X[:, 1]])
    Xc = np.column_stack([X, np.full(len(X), 0.4)])
    net0 = mlp.init(3, 2, np.random.default_rng(6), hidden=(20, 20), X=Xc, U=U)
    trained, _ = mlp.train(net0, Xc, U, iterations=500, rng=np.random.default_rng(7), lr=1e-2)
    moved = Xc.copy()
    moved[:, 2] += 0.01
    for n in (net0, trained, mlp.rewhiten(trained, Xc)):
        assert np.array_equal(mlp.forward(n, moved), mlp.forward(n, Xc))
        assert np.all(mlp.jacobian(n, Xc[:5])[:, :, 2] == 0.0)
    # the other inputs are learned as usual
    assert np.sqrt(np.mean((mlp.forward(trained, Xc) - U) ** 2)) < 0.1
    # a column that varies in a later training set is learned again after rewhitening
    Xv = Xc.copy()
    Xv[:, 2] = rng.uniform(-1, 1, len(X))
    U2 = U + Xv[:, 2:3]
    again, _ = mlp.train(mlp.rewhiten(trained, Xv), Xv, U2, iterations=500, rng=np.random.default_rng(8), lr=1e-2)
    assert np.abs(mlp.jacobian(again, Xv[:20])[:, :, 2] - 1.0).mean() < 0.2


def test_the_public_backward_pass_is_the_training_gradient():
    n, (X, U) = net(), XU()
    Y, cache_ = mlp.forward_cache(n, X)
    grads, grad_X = mlp.backward(n, cache_, 2.0 / len(X) * (Y - U))
    L, grads_ref, grad_X_ref = mlp.loss_and_grad(n, X, U)
    for (gW, gb), (rW, rb) in zip(grads, grads_ref):
        np.testing.assert_allclose(gW, rW, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(gb, rb, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(grad_X, grad_X_ref, rtol=1e-12, atol=1e-15)


def test_psd_checks_do_not_depend_on_units():
    """A covariance that is PSD up to rounding passes in any units; rounding-level noise from a
    fit that interpolates its samples passes; a clearly indefinite one fails in all units."""
    rng = np.random.default_rng(9)
    A = rng.standard_normal((6, 3))
    S = A @ A.T  # rank 3: eigenvalues of +-rounding
    for scale in (1e-6, 1.0, 1e3, 1e6):
        D = np.diag([scale, 1.0, 1.0, scale, 1.0, 1.0])
        validate.psd("S", D @ S @ D)
        with pytest.raises(ValueError, match="S must be positive semi-definite"):
            validate.psd("S", D @ (S - 0.1 * np.eye(6)) @ D)
    # pure rounding at the states' scale (what an interpolating fit leaves as its noise)
    E = 1e-16 * rng.standard_normal((6, 6))
    validate.psd("noise", E + E.T, scale=np.ones(6))
