"""The soft cost of the pipeline's NLP as a factor graph, for the peers GTSAM and Ceres.

Factors, one kind per set of items the terms' scopes give: one per knot (its observation
terms D and G: the knot's pose and the shape), one per motion interval (K and L: the
interval's two poses and the shape, through c: the factor between consecutive poses, as an
odometry factor would sit; with them the free space F, whose scope, every interval, is the
same set where the log has no gap), one per interval across a gap (the gap prior; and F
there, a kind of its own with F's every interval where motion and every interval differ),
and one for the shape (the spacing S, and the centroid gauge as residuals weighted by
sqrt(centroid_weight), as for trf). Variables (a GTSAM key, a Ceres parameter block): the
shape, each pose, each free global scalar, holding only their free entries (the gauge theta
of knot 0 is a constant inside the factors of knot 0, so it stays exactly fixed).

Each kind is evaluated by one small CasADi function made from the same term registry as the
NLP: the NLP built on 2 knots and one interval (a motion interval, or for the gap prior a
cut one), its rows of that kind selected and expanded
to SX, so that a factor evaluates its own rows only, with the same SX functions and the same
structured Jacobians; a factor's data (its knot's observation, its interval's raw steps,
the weights) is its row of a per-kind parameter table. Together the factors reproduce the
pipeline's residual vector (tests/peers/test_factors.py). Units: mm and rad.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.base import clock


@dataclass
class Factor:
    """One factor: its kind, item (knot, interval or 0), variables and where they go."""

    kind: str
    item: int  # row of the kind's tables
    variables: list[int]  # variable ids, in block order
    positions: list[np.ndarray]  # per variable: its entries' places in the small x
    jacobian_columns: list[np.ndarray]  # per variable: its columns of the kind's Jacobian


@dataclass
class _Kind:
    rows: int
    r: Any  # (x_small, p_small) -> r  (buffer evaluation)
    rj: Any  # (x_small, p_small) -> (r, J dense rows x cols, column-major)
    x: np.ndarray
    p: np.ndarray
    r_out: np.ndarray
    rj_out: tuple[np.ndarray, np.ndarray]
    x_template: np.ndarray  # (items, n_x small): the start's values (the fixed entries)
    params: np.ndarray  # (items, n_p small)
    n_cols: int
    function: Any = None  # (x_small, p_small) -> r, the expanded SX function (symforce peer)
    jac_function: Any = None  # (x_small, p_small) -> (r, J), expanded SX (native Ceres peer)


class FactorModel:
    """The factors of ``nlp``'s soft cost at parameters ``p``, with ``x0`` for the fixed
    entries and ``free`` the indices of the free variables of x.

    ``variables``: per variable id, the indices in x of its free entries; ``tables``: per
    kind its factors as arrays (:class:`KindTable`, built without a loop over the factors);
    ``factors``: the factors one by one, shape factor first (a factor whose variables are
    all fixed, as the shape's in mode P, is a constant of the cost and left out).
    ``evaluate`` counts its wall time in ``model_s``."""

    def __init__(self, nlp: Any, x0: np.ndarray, p: np.ndarray, free: np.ndarray,
                 centroid_weight: float) -> None:
        from tactile_nlp.nlp.formulation import build

        s, lay = nlp.structure, nlp.layout
        if s.motion != "soft":
            raise ValueError("factor-graph peers take least squares: build the NLP soft")
        # the 2-knot NLPs whose interval 0 is a motion interval, or a cut one (gap prior)
        smalls = [build(replace(s, n_knots=2, threads=1, motion_intervals=(0,),
                                cut_intervals=()), nlp.terms)]
        if s.cut_intervals:
            smalls.append(build(replace(s, n_knots=2, threads=1, motion_intervals=(),
                                        cut_intervals=(0,)), nlp.terms))
        self.small = smalls[0]
        self.model_s = 0.0
        self.calls = {"r": 0, "rj": 0}
        x0 = np.asarray(x0, dtype=float)
        is_free = np.zeros(lay.n_x, dtype=bool)
        is_free[np.asarray(free, dtype=int)] = True
        blocks = _blocks(lay)
        self.variables: list[np.ndarray] = []
        var_of_block: dict[tuple, int] = {}
        for key, idx in blocks.items():
            f = idx[is_free[idx]]
            if len(f):
                var_of_block[key] = len(self.variables)
                self.variables.append(f)
        self.var_names = list(var_of_block)
        self.variables_block = blocks
        self.kinds: dict[str, _Kind] = {}
        self.tables: list[KindTable] = []
        self._factors: list[Factor] | None = None
        small_blocks = _blocks(self.small.layout)  # the same layout in every small NLP
        var_of_x = np.full(lay.n_x, -1, dtype=np.int64)  # each entry's block's variable
        for v, key in enumerate(self.var_names):
            var_of_x[blocks[key]] = v
        for kind, names, items in _kind_groups(nlp):
            small = _small_with(smalls, [t for t in nlp.terms if t.name in names])
            r_expr, j_expr, local = _kind_rows(small, names, centroid_weight)
            cols = np.concatenate([small_blocks[b] for b in local])
            knots = np.array(_knots_of(kind, items, lay.n_knots), dtype=np.int64).reshape(-1, 2)
            big = {b: _big_index(b, knots, lay) for b in small_blocks}
            self.kinds[kind] = self._make_kind(small, kind, r_expr, j_expr[:, cols.tolist()],
                                               items, knots, lay, p, x0, small_blocks, big)
            col_of = np.full(self.small.layout.n_x, -1, dtype=np.int64)
            col_of[cols] = np.arange(len(cols))
            self.tables.append(_table(kind, local, small_blocks, big, is_free, var_of_x,
                                      col_of))

    @property
    def factors(self) -> list[Factor]:
        """The factors one by one (made from :attr:`tables` on first use)."""
        if self._factors is None:
            self._factors = [f for t in self.tables for f in t.factors()]
        return self._factors

    def _make_kind(self, small: Any, kind: str, r_expr: ca.MX, j_expr: ca.MX,
                   items: np.ndarray, knots: np.ndarray, lay: Any, p: np.ndarray,
                   x0: np.ndarray, small_blocks: dict, big: dict) -> _Kind:
        xs, ps = small.x, small.p
        f_r = ca.Function(f"{kind}_r", [xs, ps], [r_expr]).expand()
        f_rj = ca.Function(f"{kind}_rj", [xs, ps], [r_expr, ca.densify(j_expr)]).expand()
        x = np.zeros(small.layout.n_x)
        pp = np.zeros(small.layout.n_p)
        r_out = np.zeros(r_expr.shape[0])
        rj_out = (np.zeros(r_expr.shape[0]), np.zeros(j_expr.shape[0] * j_expr.shape[1]))
        bufs = []
        for fn, outs in ((f_r, (r_out,)), (f_rj, rj_out)):
            buf, ev = fn.buffer()
            buf.set_arg(0, memoryview(x))
            buf.set_arg(1, memoryview(pp))
            for i, o in enumerate(outs):
                buf.set_res(i, memoryview(o))
            bufs.append((buf, ev))
        self._keep = getattr(self, "_keep", []) + [b for b, _ in bufs]
        interval = np.asarray(_interval_of(kind, items, lay.n_knots), dtype=np.int64)
        params = _small_params(small.layout, lay, p, knots, interval)
        template = np.zeros((len(items), small.layout.n_x))
        for b, idx in small_blocks.items():
            template[:, idx] = x0[big[b]]
        return _Kind(r_expr.shape[0], bufs[0][1], bufs[1][1], x, pp, r_out, rj_out, template,
                     params, j_expr.shape[1], f_r, f_rj)

    def evaluate(self, f: Factor, values: list[np.ndarray], jacobian: bool
                 ) -> tuple[np.ndarray, list[np.ndarray] | None]:
        """Factor ``f``'s weighted residual rows at its variables' ``values`` and, if
        asked, its Jacobian block per variable (rows x the variable's size)."""
        kd = self.kinds[f.kind]
        kd.x[:] = kd.x_template[f.item]
        for pos, v in zip(f.positions, values):
            kd.x[pos] = v
        kd.p[:] = kd.params[f.item]
        t0 = clock.now()
        if jacobian:
            kd.rj()
            self.calls["rj"] += 1
        else:
            kd.r()
            self.calls["r"] += 1
        self.model_s += clock.now() - t0
        if not jacobian:
            return kd.r_out.copy(), None
        J = kd.rj_out[1].reshape(kd.n_cols, kd.rows).T
        return kd.rj_out[0].copy(), [np.ascontiguousarray(J[:, c]) for c in f.jacobian_columns]

    def values_of(self, x: np.ndarray) -> list[np.ndarray]:
        """Each variable's value in the whole vector x."""
        return [np.asarray(x, dtype=float)[idx].copy() for idx in self.variables]

    def x_of(self, x0: np.ndarray, values: list[np.ndarray]) -> np.ndarray:
        """The whole vector: x0 with the variables' values put in."""
        x = np.asarray(x0, dtype=float).copy()
        for idx, v in zip(self.variables, values):
            x[idx] = v
        return x


@dataclass
class KindTable:
    """The factors of one kind as arrays: row k of the kind's tables is factor ``rows[k]``'s
    item; per local block of the kind (in block order), each factor's variable id (-1:
    the block is wholly fixed there), which of the block's entries are free, their places
    in the small x and their columns of the kind's Jacobian."""

    kind: str
    rows: np.ndarray  # (n,) the kept items' rows (a factor with a free variable)
    var: np.ndarray  # (n, blocks) variable id, -1 for none
    mask: list[np.ndarray]  # per block (n, size): free entries
    positions: list[np.ndarray]  # per block (size,): places in the small x
    columns: list[np.ndarray]  # per block (size,): columns of the kind's Jacobian

    def factors(self) -> list[Factor]:
        out = []
        for k, item in enumerate(self.rows.tolist()):
            variables, positions, cols = [], [], []
            for b in range(self.var.shape[1]):
                if self.var[k, b] >= 0:
                    m = self.mask[b][k]
                    variables.append(int(self.var[k, b]))
                    positions.append(self.positions[b][m])
                    cols.append(self.columns[b][m])
            out.append(Factor(self.kind, item, variables, positions, cols))
        return out

    def pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Flat, factor by factor and block by block: the number of variables of each
        factor, each (factor, variable) pair's variable id, and the pairs' entries' places
        in the small x and Jacobian columns, entry by entry."""
        has = self.var >= 0
        width = max((len(p) for p in self.positions), default=0)
        n, nb = self.var.shape
        pos = np.full((n, nb, width), -1, dtype=np.int64)
        col = np.full((n, nb, width), -1, dtype=np.int64)
        keep = np.zeros((n, nb, width), dtype=bool)
        for b in range(nb):
            size = len(self.positions[b])
            pos[:, b, :size] = self.positions[b]
            col[:, b, :size] = self.columns[b]
            keep[:, b, :size] = self.mask[b] & has[:, b:b + 1]
        return has.sum(axis=1), self.var[has], pos[keep], col[keep]


def _table(kind: str, local: list, small_blocks: dict, big: dict, is_free: np.ndarray,
           var_of_x: np.ndarray, col_of: np.ndarray) -> KindTable:
    """The kind's factors as a :class:`KindTable` (vectorised over its items)."""
    masks = [is_free[big[b]] for b in local]
    # every entry of a block maps to the block's variable (-1: the block has none)
    var = np.stack([np.where(m.any(axis=1), var_of_x[big[b][:, 0]], -1)
                    for b, m in zip(local, masks)], axis=1)
    rows = np.flatnonzero((var >= 0).any(axis=1))
    return KindTable(kind, rows, var[rows], [m[rows] for m in masks],
                     [small_blocks[b] for b in local], [col_of[small_blocks[b]] for b in local])


def _big_index(b: tuple, knots: np.ndarray, lay: Any) -> np.ndarray:
    """(items, size) indices in the big x of small block ``b`` at each factor's ``knots``."""
    n = len(knots)
    if b[0] == "pose":
        return lay.pose_slice.start + 3 * knots[:, b[1]][:, None] + np.arange(3)[None, :]
    if b[0] == "shape":
        return np.broadcast_to(np.arange(lay.shape_slice.start, lay.shape_slice.stop),
                               (n, lay.shape_slice.stop - lay.shape_slice.start))
    return np.full((n, 1), lay.global_index(b[1]))


def _small_params(small: Any, lay: Any, p: np.ndarray, knots: np.ndarray,
                  interval: np.ndarray) -> np.ndarray:
    """Each factor's small p (rows): shared fields copied, its knots' and its interval's
    entries of the per-knot and per-interval fields ."""
    from tactile_nlp.nlp.layout import Structure

    out = np.zeros((len(knots), small.n_p))
    st = Structure(lay.n_points, lay.n_knots, lay.steps_per_interval)
    for f in small.fields:
        big, sm = p[lay.p_fields[f.name]], small.p_fields[f.name]
        rows, cols = f.entry_shape(st)
        size = rows * cols
        if f.per is None:
            out[:, sm] = big
        elif f.per == "knot":
            table = big.reshape(-1, size)
            out[:, sm] = np.hstack([table[knots[:, 0]], table[knots[:, 1]]])
        else:
            out[:, sm] = big.reshape(-1, size)[interval]
    return out


def _blocks(lay: Any) -> dict[tuple, np.ndarray]:
    """The variable blocks of a layout: ('shape',), ('pose', t), ('global', name)."""
    out: dict[tuple, np.ndarray] = {("shape",): np.arange(lay.shape_slice.start,
                                                           lay.shape_slice.stop)}
    for t in range(lay.n_knots):
        out[("pose", t)] = lay.pose_slice.start + 3 * t + np.arange(3)
    for g in lay.globals:
        out[("global", g)] = np.array([lay.global_index(g)])
    return out


def _knots_of(kind: str, items: np.ndarray, n_knots: int) -> list[tuple[int, int]]:
    """The big NLP's knots that the small NLP's knots 0 and 1 stand for."""
    if kind == "knot":
        return [(int(t), int(t)) for t in items]
    if kind == "shape":
        return [(0, min(1, n_knots - 1))] * len(items)
    return [(int(j), int(j) + 1) for j in items]  # a kind of intervals


def _interval_of(kind: str, items: np.ndarray, n_knots: int) -> list[int]:
    last = max(n_knots - 2, 0)
    if kind == "shape":
        return [0] * len(items)
    return [int(min(j, last)) for j in items]


def _kind_groups(nlp: Any) -> list[tuple[str, set[str], np.ndarray]]:
    """The factor kinds of ``nlp``: (name, its terms, its items), shape first. Terms per
    interval whose scopes give the same intervals share a kind (K, L and F where the log has
    no gap), named after the first one's scope ("interval": the motion intervals,
    "every_interval", "cut")."""
    s = nlp.structure
    present = set(nlp.residual_blocks) | set(nlp.constraint_blocks or {})
    groups: dict[tuple, tuple[str, set[str], np.ndarray]] = {}
    for t in nlp.terms:
        if t.name not in present:
            continue
        if t.scope.per is None:
            key, name, items = ("shape",), "shape", np.zeros(1, dtype=int)
        elif t.scope.per == "knot":
            key, name, items = ("knot",), "knot", np.arange(s.n_knots)
        else:
            items = np.asarray(t.scope.items(s), dtype=int)
            key, name = ("interval", tuple(items.tolist())), t.scope.name.replace(" ", "_")
        if len(items):
            groups.setdefault(key, (name, set(), items))[1].add(t.name)
    order = {"shape": 0, "knot": 1}
    return sorted(groups.values(), key=lambda g: order.get(g[0], 2))


def _small_with(smalls: list, terms: list) -> Any:
    """The small NLP in which every one of ``terms`` has an item 0 (a per-interval term:
    its scope takes the small NLP's only interval)."""
    for small in smalls:
        present = set(small.residual_blocks) | set(small.constraint_blocks or {})
        if all(t.name in present and 0 in t.scope.items(small.structure) for t in terms):
            return small
    raise ValueError(f"no 2-knot NLP holds the terms {[t.name for t in terms]} together")


def _kind_rows(small: Any, names: set[str], centroid_weight: float) -> tuple[ca.MX, ca.MX,
                                                                               list]:
    """The weighted residual rows of the terms ``names`` at item 0 of the small NLP (MX of
    the small x, p), their Jacobian rows over the whole small x, and the small blocks they
    touch."""
    n_g = small.g.shape[0]
    j_g = small.jac_g.call([small.x, small.p])[1] if n_g else ca.MX(0, small.layout.n_x)
    w = float(np.sqrt(centroid_weight))
    r_parts, j_parts = [], []
    for t in small.terms:
        if t.name not in names:
            continue
        for blocks, vec, jac, scale in (
            (small.residual_blocks, small.residuals, small.residual_jacobian, 1.0),
            (small.constraint_blocks or {}, small.g, j_g, w),
        ):
            if t.name not in blocks:
                continue
            sl = blocks[t.name]
            n = t.rows_for(small.structure) if t.scope.per is not None else sl.stop - sl.start
            rows = list(range(sl.start, sl.start + n))  # item 0 of the small NLP
            r_parts.append(scale * vec[rows])
            j_parts.append(scale * jac[rows, :])
    jac = ca.vertcat(*j_parts)
    touched = set(np.asarray(jac.sparsity().get_col(), dtype=int).tolist())
    local = [b for b, idx in _blocks(small.layout).items() if touched & set(idx.tolist())]
    return ca.vertcat(*r_parts), jac, local
