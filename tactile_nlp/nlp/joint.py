"""One NLP over many logs: each log's own NLP (:func:`tactile_nlp.nlp.formulation.build`) with
its decision vector a constant sparse map of one joint vector, ``x_i = M_i X``.

What the logs share sits once in X and is mapped into every log's x_i (calibrate: the
physics; shape from many pushes: the outline); the rest is each log's own. The joint
residuals, constraints and their Jacobians are the logs' stacked, each log's structured
Jacobian times its M_i, so the joint Gauss-Newton Hessian keeps the logs' sparsity. Symbolic
only: :mod:`tactile_nlp.estimate.joint_solver` solves it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from tactile_nlp.nlp.formulation import TactileNLP


def sparse_dm(m: sp.spmatrix) -> ca.DM:
    """A scipy sparse matrix as a CasADi DM with the same sparsity."""
    csc = sp.csc_matrix(m)
    csc.sort_indices()
    sparsity = ca.Sparsity(m.shape[0], m.shape[1], csc.indptr.tolist(), csc.indices.tolist())
    return ca.DM(sparsity, csc.data)  # data in CasADi's column-major order


def selection_map(n_x: int, n: int, pairs: Sequence[tuple[int, int, float]]) -> sp.csr_matrix:
    """M (n_x x n) with M[row, col] = scale for each (row, col, scale): x_i = M X."""
    rows = [r for r, _, _ in pairs]
    cols = [c for _, c, _ in pairs]
    vals = [v for _, _, v in pairs]
    return sp.csr_matrix((vals, (rows, cols)), shape=(n_x, n))


@dataclass
class JointNLP:
    """The stacked NLP of many logs in the joint vector X (CasADi MX expressions)."""

    X: ca.MX
    P: ca.MX  # empty: every log's p is a constant of the joint NLP
    r: ca.MX  # stacked cost residuals (from the Jacobian evaluations)
    J: ca.MX  # d r / d X
    g: ca.MX  # stacked equality constraints (dense)
    Jg: ca.MX  # d g / d X
    r_plain: ca.MX  # the residuals alone (no Jacobian): IPOPT's trial points
    residual_blocks: list[slice]  # where each log's residuals sit in r
    constraint_blocks: list[slice]  # where each log's constraints sit in g


def stack(nlps: Sequence[TactileNLP], ps: Sequence[np.ndarray],
          maps: Sequence[sp.spmatrix],
          linear: tuple[sp.spmatrix, np.ndarray] | None = None) -> JointNLP:
    """The joint NLP of ``nlps`` (each with its parameters ``ps[i]`` and map ``maps[i]``,
    all with the same number of columns, the length of X). ``linear``: (A, b), equality
    constraints A X = b across the logs (e.g. the mean of the logs' own probe offsets held),
    after the logs' own constraints, as A X - b = 0 (not in ``constraint_blocks``)."""
    n = maps[0].shape[1]
    X = ca.MX.sym("X", n)
    P = ca.MX.sym("p", 0)
    rs, Js, gs, Jgs, plain = [], [], [], [], []
    rblocks, gblocks, r0, g0 = [], [], 0, 0
    for nlp, p, m in zip(nlps, ps, maps):
        M = sparse_dm(m)
        xi = ca.mtimes(M, X)
        res_jac = ca.Function("rj", [nlp.x, nlp.p], [nlp.residuals, nlp.residual_jacobian])
        r, j = res_jac(xi, p)
        plain.append(nlp.residual_function()(xi, p))
        g, jg = nlp.jac_g(xi, p)
        rs.append(r)
        Js.append(ca.mtimes(j, M))
        gs.append(g)
        Jgs.append(ca.mtimes(jg, M))
        rblocks.append(slice(r0, r0 + r.shape[0]))
        gblocks.append(slice(g0, g0 + g.shape[0]))
        r0 += r.shape[0]
        g0 += g.shape[0]
    if linear is not None:
        A, b = linear
        a = sparse_dm(A)
        gs.append(ca.mtimes(a, X) - ca.DM(np.asarray(b, dtype=float).reshape(-1, 1)))
        Jgs.append(ca.MX(a))
    return JointNLP(X, P, ca.vertcat(*rs), ca.vertcat(*Js), ca.densify(ca.vertcat(*gs)),
                    ca.vertcat(*Jgs), ca.vertcat(*plain), rblocks, gblocks)
