"""The arrival cost (tactile_nlp.online.arrival): on linear-Gaussian models, a moving horizon with
the marginalised prior gives exactly the full-information estimates: those of the Kalman
filter and Rauch-Tung-Striebel smoother (soft dynamics) and of the equality-constrained
batch least squares (hard dynamics with an unknown global parameter)."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.online.arrival import GaussianPrior, covariance, marginalize, null_space

DT = 0.1
F = np.array([[1.0, DT], [0.0, 1.0]])  # constant velocity
H = np.array([[1.0, 0.0]])  # position measured
Q = np.diag([1e-3, 4e-2])  # process noise
RM = np.array([[0.05]])  # measurement noise
M0, P0 = np.array([0.3, -1.0]), np.diag([1.0, 0.5])


def _isqrt(c: np.ndarray) -> np.ndarray:
    """W with W^T W = c^-1."""
    return np.linalg.cholesky(np.linalg.inv(c)).T


def _measurements(n: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.multivariate_normal(M0, P0)
    ys = []
    for _ in range(n):
        ys.append(H @ x + rng.normal(0, np.sqrt(RM[0, 0]), 1))
        x = F @ x + rng.multivariate_normal(np.zeros(2), Q)
    return np.array(ys)


def _kalman_rts(ys: np.ndarray) -> np.ndarray:
    """Smoothed means of x_0..x_k given y_0..y_k (filter forward, RTS backward)."""
    m, p = M0.copy(), P0.copy()
    filt, pf, pred, pp = [], [], [], []
    for j, y in enumerate(ys):
        if j:
            pred.append(F @ m)
            pp.append(F @ p @ F.T + Q)
            m, p = pred[-1], pp[-1]
        s = H @ p @ H.T + RM
        gain = p @ H.T @ np.linalg.inv(s)
        m, p = m + gain @ (y - H @ m), (np.eye(2) - gain @ H) @ p
        filt.append(m)
        pf.append(p)
    out = [filt[-1]]
    for j in range(len(ys) - 2, -1, -1):
        c = pf[j] @ F.T @ np.linalg.inv(pp[j])
        out.insert(0, filt[j] + c @ (out[0] - pred[j]))
    return np.array(out)


def _window_rows(prior: GaussianPrior, ys: np.ndarray, a: int) -> tuple[np.ndarray, np.ndarray]:
    """J, rhs of the linear window LS over x_a..x_k: prior, process, measurements."""
    n = len(ys) - a
    wq, wr = _isqrt(Q), _isqrt(RM)
    rows, rhs = [], []

    def row(blocks: dict[int, np.ndarray], b: np.ndarray) -> None:
        r = np.zeros((blocks[next(iter(blocks))].shape[0], 2 * n))
        for i, m in blocks.items():
            r[:, 2 * i : 2 * i + 2] = m
        rows.append(r)
        rhs.append(b)

    row({0: prior.R}, prior.R @ prior.mean)
    for i in range(n):
        row({i: wr @ H}, wr @ ys[a + i])
        if i + 1 < n:
            row({i: -wq @ F, i + 1: wq}, np.zeros(2))
    return np.vstack(rows), np.concatenate(rhs)


@pytest.mark.parametrize("window", [2, 3, 6])
def test_mhe_with_marginalised_prior_equals_the_kalman_smoother(window):
    ys = _measurements(25)
    prior = GaussianPrior(_isqrt(P0), M0.copy())
    a = 0
    for k in range(len(ys)):
        if k - a + 1 > window:  # shift: x_a leaves with its prior, measurement and process rows
            jw, bw = _window_rows(prior, ys[: k], a)
            x = np.linalg.lstsq(jw, bw, rcond=None)[0]
            leave = _window_rows(prior, ys[: a + 2], a)  # rows of x_a and x_a -> x_a+1
            jl, bl = leave[0][:-1], leave[1][:-1]  # without the measurement of x_a+1
            v = x[: 4]
            p = marginalize(jl, jl @ v - bl, np.zeros((0, 4)), np.array([2, 3]))
            prior = GaussianPrior(p.R, v[2:4] + p.mean)
            a += 1
        jw, bw = _window_rows(prior, ys[: k + 1], a)
        x = np.linalg.lstsq(jw, bw, rcond=None)[0].reshape(-1, 2)
        smooth = _kalman_rts(ys[: k + 1])
        np.testing.assert_allclose(x, smooth[a:], rtol=1e-9, atol=1e-10)


def test_hard_dynamics_with_a_global_parameter_equal_the_constrained_batch():
    """x_j+1 = F x_j + B theta exactly; theta unknown (a window-global variable)."""
    rng = np.random.default_rng(7)
    b_mat = np.array([[0.0, 0.02], [0.1, -0.05]])
    theta, x = np.array([0.4, -0.3]), np.array([0.2, 0.1])
    ys = []
    for _ in range(18):
        ys.append(H @ x + rng.normal(0, 0.2, 1))
        x = F @ x + b_mat @ theta
    ys = np.array(ys)
    wr = _isqrt(RM)
    prior0 = GaussianPrior(np.diag([1.0, 1.0, 0.5, 0.5]), np.zeros(4))  # on (x_0, theta)

    def solve(prior: GaussianPrior, a: int, k: int) -> np.ndarray:
        """min over (x_a..x_k, theta) s.t. the dynamics, by KKT: z = [x_a.., theta]."""
        n = k - a + 1
        nz = 2 * n + 2
        rows, rhs = [], []
        sel = np.zeros((4, nz))
        sel[0:2, 0:2], sel[2:4, nz - 2:] = np.eye(2), np.eye(2)
        rows.append(prior.R @ sel)
        rhs.append(prior.R @ prior.mean)
        for i in range(n):
            r = np.zeros((1, nz))
            r[:, 2 * i : 2 * i + 2] = wr @ H
            rows.append(r)
            rhs.append(wr @ ys[a + i])
        cons = np.zeros((2 * (n - 1), nz))
        for i in range(n - 1):
            c = cons[2 * i : 2 * i + 2]
            c[:, 2 * i : 2 * i + 2], c[:, 2 * i + 2 : 2 * i + 4] = -F, np.eye(2)
            c[:, nz - 2:] = -b_mat
        j, bb = np.vstack(rows), np.concatenate(rhs)
        kkt = np.block([[2 * j.T @ j, cons.T], [cons, np.zeros((len(cons), len(cons)))]])
        sol = np.linalg.solve(kkt, np.r_[2 * j.T @ bb, np.zeros(len(cons))])
        return sol[:nz]

    window, prior, a = 4, prior0, 0
    for k in range(len(ys)):
        if k - a + 1 > window:
            z = solve(prior, a, k - 1)
            # leaving: the prior on (x_a, theta), the measurement of x_a, the step a -> a+1
            # v = (x_a, x_a+1, theta)
            v = np.r_[z[0:4], z[-2:]]
            jl = np.zeros((5, 6))
            jl[0:4, 0:2], jl[0:4, 4:6] = prior.R[:, 0:2], prior.R[:, 2:4]
            jl[4, 0:2] = wr @ H
            res = jl @ v - np.r_[prior.R @ prior.mean, wr @ ys[a]]
            cons = np.hstack([-F, np.eye(2), -b_mat])
            p = marginalize(jl, res, cons, np.array([2, 3, 4, 5]))
            prior = GaussianPrior(p.R, v[2:6] + p.mean)
            a += 1
        z = solve(prior, a, k)
        full = solve(prior0, 0, k)
        np.testing.assert_allclose(z[:-2], full[2 * a : -2], rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(z[-2:], full[-2:], rtol=1e-8, atol=1e-9)


def test_null_space_and_covariance():
    a = np.array([[1.0, 1.0, 0.0]])
    z = null_space(a)
    assert z.shape == (3, 2)
    np.testing.assert_allclose(a @ z, 0, atol=1e-14)
    np.testing.assert_allclose(z.T @ z, np.eye(2), atol=1e-14)
    assert null_space(np.zeros((0, 4))).shape == (4, 4)
    p = GaussianPrior(np.array([[2.0, 1.0], [0.0, 0.5]]), np.zeros(2))
    np.testing.assert_allclose(covariance(p), np.linalg.inv(p.R.T @ p.R))


def test_a_direction_no_row_sees_gets_no_information():
    """Kept v1, v2; hidden v0 is only in the first row, which minimising over v0 absorbs;
    the second row informs v1 (mean: its residual's zero), nothing informs v2."""
    jac = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 0.0]])
    p = marginalize(jac, np.array([0.5, -1.0]), np.zeros((0, 3)), np.array([1, 2]))
    np.testing.assert_allclose(p.information, [[1.0, 0.0], [0.0, 0.0]], atol=1e-14)
    assert p.mean[0] == pytest.approx(1.0, rel=1e-12)
