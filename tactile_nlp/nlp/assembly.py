"""Evaluation of the residual terms over their items, and their structured Jacobians.

Each group of terms that share one SX function is evaluated once per item by that
function ``map``ped over the items inside the MX graph (the graph size does not grow with
T). For the derivatives, a second SX function per group ("placed Jacobian") returns, per
item and term, the weighted rows and the transposed Jacobian block J_item^T over the
item's own variables, stacked in the order they have in x: the shape (directly, or through
a global scalar that is a function of the shape: the chain rule through c is one outer
product per item), the item's poses in knot order, the free global scalars. Because that
order is x's order, the mapped output's nonzeros are already the nonzeros of the term's
block of J^T in CasADi's column-major order: the block's sparsity is the item's pattern
with its rows moved to their places in x (numpy arithmetic, no sort, no gather of
nonzeros), and J^T is the horizontal concatenation of the term blocks in residual order.

Why per item: CasADi's MX Jacobian of the mapped graph propagates every shape direction
through every raw motion step (c depends on the whole shape), about 20 directions per
interval; here each interval differentiates only with respect to its two poses and the
scalar c.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from tactile_nlp.nlp.functions import SX_OPTIONS
from tactile_nlp.nlp.layout import Layout, ParamField, Structure, global_scalar
from tactile_nlp.nlp.terms import GlobalInput, PoseInput, ShapeInput, Term


def map_items(f: ca.Function, n: int, threads: int) -> ca.Function:
    """f evaluated n times: serially, or in ``threads`` chunks on as many threads (the same
    numbers: each evaluation is independent)."""
    if threads > 1 and n >= 2 * threads:
        return f.map(n, "thread", threads)
    return f.map(n)


@cache
def dense_jacobian_function(
    f: ca.Function, wrt: tuple[int, ...], outs: tuple[int, ...]
) -> ca.Function:
    """SX function with f's inputs and outputs (f's outputs ``outs``, then their dense
    Jacobian, stacked, with respect to inputs ``wrt``, stacked and vectorised column-major).

    The values come with the Jacobian because they share its forward sweep: a caller that
    needs both gets them from one evaluation."""
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    res = f.call(args)
    y = ca.vertcat(*[ca.vec(res[i]) for i in outs])
    z = ca.vertcat(*[ca.vec(args[i]) for i in wrt])
    return ca.Function(f"{f.name()}_jac", args,
                       [res[i] for i in outs] + [ca.densify(ca.jacobian(y, z))], SX_OPTIONS)


@dataclass
class Group:
    """Active terms evaluated by one SX function over the same items."""

    terms: list[tuple[Term, str]]  # (term, role), in registry order
    function: ca.Function
    items: np.ndarray

    @property
    def first(self) -> Term:
        return self.terms[0][0]


def group_terms(structure: Structure, terms: tuple[Term, ...]) -> list[Group]:
    """The terms this structure uses (a role, at least one item), grouped by function."""
    names = [t.name for t in terms]
    if len(set(names)) != len(names):
        raise ValueError(f"term names must be unique: {names}")
    groups: dict[tuple, Group] = {}
    for t in terms:
        role = t.role(structure)
        items = np.asarray(t.scope.items(structure), dtype=int)
        if role is None or len(items) == 0:
            continue
        f = t.function(structure)
        n_rows = f.size1_out(t.output) * f.size2_out(t.output)
        if n_rows != t.rows_for(structure):
            raise ValueError(f"term {t.name}: declares {t.rows} rows, its function gives "
                             f"{n_rows}")
        key = (f, t.scope, t.inputs, t.jacobian, t.cse)
        groups.setdefault(key, Group([], f, items)).terms.append((t, role))
    return list(groups.values())



def input_source(inp: object, structure: Structure) -> str:
    """How a term's input enters the Jacobian: 'pose', 'shape', 'free' (a global variable),
    'derived' (a global function of the shape) or 'fixed' (parameters)."""
    if isinstance(inp, PoseInput):
        return "pose"
    if isinstance(inp, ShapeInput):
        return "shape"
    if isinstance(inp, GlobalInput):
        return {"free": "free", "shape": "derived", "parameter": "fixed"}[
            global_scalar(inp.name).source(structure)]
    return "fixed"

class Symbols:
    """The MX views of x and p that the terms read, built once per NLP."""

    def __init__(self, structure: Structure, layout: Layout, x: ca.MX, p: ca.MX) -> None:
        self.structure, self.layout, self.x, self.p = structure, layout, x, p
        N, T = layout.n_points, layout.n_knots
        self.shape = ca.reshape(x[layout.shape_slice], N, 2)
        self.poses = ca.reshape(x[layout.pose_slice], 3, T)
        w = p[layout.p_fields["weights"]]
        self.sqrt_weights = {k: ca.sqrt(w[i]) for i, k in enumerate(layout.weight_keys)}
        self._globals: dict[str, ca.MX] = {}
        self._gradients: dict[str, ca.MX] = {}

    def source(self, inp: object) -> str:
        """How an input enters the Jacobian (:func:`input_source`)."""
        return input_source(inp, self.structure)

    def field(self, f: ParamField, items: np.ndarray) -> ca.MX:
        v = self.p[self.layout.p_fields[f.name]]
        rows, cols = f.entry_shape(self.structure)
        if f.per is None:
            return ca.reshape(v, rows, cols)
        return _columns(ca.reshape(v, rows * cols, f.count(self.structure)), items)

    def global_value(self, name: str) -> ca.MX:
        if name not in self._globals:
            g = global_scalar(name)
            src = g.source(self.structure)
            if src == "free":
                self._globals[name] = self.x[self.layout.global_index(name)]
            elif src == "shape":
                self._globals[name] = self._scale(g) * g.of_shape(self.layout.n_points)(
                    self.shape)
            else:
                self._globals[name] = self.field(g.parameter, np.zeros(1, int))
        return self._globals[name]

    def global_gradient(self, name: str) -> ca.MX:
        """d value / d vec(shape), 2N x 1, of a global that is a function of the shape."""
        if name not in self._gradients:
            g = global_scalar(name)
            f = g.of_shape(self.layout.n_points)
            grad = dense_jacobian_function(f, (0,), (0,))(self.shape)[1].T
            self._gradients[name] = self._scale(g) * grad
        return self._gradients[name]

    def _scale(self, g: object) -> ca.MX:
        """The parameter a global that is a function of the shape is multiplied by (1)."""
        scale = getattr(g, "scale", None)
        if scale is None or scale.name not in self.layout.p_fields:  # (no term reads it)
            return ca.MX(1.0)
        return self.field(scale, np.zeros(1, int))

    def argument(self, inp: object, items: np.ndarray) -> ca.MX:
        if isinstance(inp, PoseInput):
            return _columns(self.poses, inp.knot(items))
        if isinstance(inp, ShapeInput):
            return self.shape
        if isinstance(inp, GlobalInput):
            return self.global_value(inp.name)
        return self.field(inp, items)

    def scale(self, t: Term, role: str) -> ca.MX:
        """sqrt(alpha) of a weighted cost term, else 1."""
        if role == "cost" and t.weight is not None:
            return self.sqrt_weights[t.weight.key]
        return ca.MX(1.0)


def _columns(m: ca.MX, cols: np.ndarray) -> ca.MX:
    """Columns ``cols`` of m: the whole matrix, a slice if contiguous, else a list."""
    cols = np.asarray(cols, dtype=int)
    n = len(cols)
    if n and np.array_equal(cols, np.arange(cols[0], cols[0] + n)):
        if cols[0] == 0 and n == m.shape[1]:
            return m
        return m[:, int(cols[0]) : int(cols[0]) + n]
    return m[:, cols.tolist()]


def _call(sym: Symbols, f: ca.Function, group: Group, extra: list[ca.MX]) -> list[ca.MX]:
    """f on the group's arguments (+ shared ``extra`` ones), mapped over its items."""
    args = [sym.argument(inp, group.items) for inp in group.first.inputs] + extra
    if group.first.scope.per is None:
        return f.call(args)
    return map_items(f, len(group.items), sym.structure.threads).call(args)


def evaluate(sym: Symbols, group: Group) -> dict[str, ca.MX]:
    """Each term's rows (weighted if a cost), item-major, from the plain function."""
    out = _call(sym, group.function, group, [])
    values = {}
    for t, role in group.terms:
        v = ca.vec(out[t.output])
        values[t.name] = sym.scale(t, role) * v if role == "cost" and t.weight else v
    return values


def _free_globals_in_x_order(sym: Symbols, group: Group) -> tuple[int, ...]:
    free = [i for i, inp in enumerate(group.first.inputs) if sym.source(inp) == "free"]
    return tuple(sorted(free, key=lambda i: sym.layout.global_index(group.first.inputs[i].name)))


@cache
def placed_jacobian_function(
    f: ca.Function, jac: ca.Function | None, outputs: tuple[int, ...], sources: tuple[str, ...],
    free_order: tuple[int, ...], n_points: int, cse: bool,
) -> ca.Function:
    """SX function (f's inputs, one scale per output in ``outputs``, d global / d vec(shape)
    per 'derived' input) -> per output: (scale * rows, scale * J_item^T) with J_item^T's
    rows in x order: the shape, the pose inputs in input order, the free globals.

    ``jac``: the term's own Jacobian function (f's outputs, then d[outputs] / d[inputs that
    are not 'fixed']); None: CasADi AD of f, dense."""
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    wrt = [i for i, s in enumerate(sources) if s != "fixed"]
    if jac is None:
        res = f.call(args)
        y = ca.vertcat(*[ca.vec(r) for r in res])
        res.append(ca.densify(ca.jacobian(y, ca.vertcat(*[ca.vec(args[i]) for i in wrt]))))
    else:
        res = jac.call(args)
    J = res[-1]
    col, start = {}, 0
    for i in wrt:
        col[i] = slice(start, start + args[i].numel())
        start += args[i].numel()
    row, start = {}, 0
    for o in range(f.n_out()):
        row[o] = slice(start, start + f.numel_out(o))
        start += f.numel_out(o)
    scales = [ca.SX.sym(f"scale_{f.name_out(o)}") for o in outputs]
    grads = {i: ca.SX.sym(f"d{f.name_in(i)}_dshape", 2 * n_points)
             for i in wrt if sources[i] == "derived"}
    outs = []
    for o, s in zip(outputs, scales):
        block = {i: J[row[o], col[i]] * s for i in wrt}
        shape_part = [block[i] for i in wrt if sources[i] == "shape"]
        shape_part += [ca.mtimes(block[i], g.T) for i, g in grads.items()]
        segments = [sum(shape_part[1:], shape_part[0])] if shape_part else []
        segments += [block[i] for i in wrt if sources[i] == "pose"]
        segments += [block[i] for i in free_order]
        jt = ca.horzcat(*segments).T if segments else ca.SX(0, f.numel_out(o))
        outs += [ca.vec(res[o]) * s, jt]
    return ca.Function(f"{f.name()}_placed", args + scales + list(grads.values()), outs,
                       SX_OPTIONS if cse else {})


def _x_rows(sym: Symbols, group: Group, sources: tuple[str, ...],
            free_order: tuple[int, ...]) -> np.ndarray:
    """(items, local rows): where each row of an item's J_item^T sits in x."""
    lay, n = sym.layout, len(group.items)
    inputs = group.first.inputs
    cols = []
    if "shape" in sources or "derived" in sources:
        cols.append(np.broadcast_to(np.arange(2 * lay.n_points), (n, 2 * lay.n_points)))
    for inp, s in zip(inputs, sources):
        if s == "pose":
            knots = inp.knot(group.items)
            cols.append(lay.pose_slice.start + 3 * knots[:, None] + np.arange(3)[None, :])
    cols += [np.full((n, 1), lay.global_index(inputs[i].name)) for i in free_order]
    rows = np.hstack(cols) if cols else np.zeros((n, 0), dtype=int)
    if np.any(np.diff(rows, axis=1) <= 0):
        raise ValueError(f"terms {', '.join(t.name for t, _ in group.terms)}: pose inputs "
                         "must be declared in increasing knot order")
    return rows


def _block_sparsity(local: ca.Sparsity, x_rows: np.ndarray, n_x: int) -> ca.Sparsity:
    """Sparsity (n_x, rows * items) of a term's block of J^T: item i's local pattern with
    local row l moved to x_rows[i, l] (an increasing map: the nonzero order is kept)."""
    n, nnz = x_rows.shape[0], local.nnz()
    colind = np.asarray(local.colind())[:-1]
    starts = (colind[None, :] + nnz * np.arange(n)[:, None]).ravel()
    rows = x_rows[:, np.asarray(local.row(), dtype=int)].ravel()
    return ca.Sparsity(n_x, local.size2() * n, np.r_[starts, n * nnz].tolist(), rows.tolist())


def jacobian_blocks(sym: Symbols, group: Group) -> dict[str, tuple[ca.MX, ca.MX]]:
    """Per term of the group: (its rows, weighted if a cost; its block of J^T, n_x x rows)
    from one mapped evaluation of the placed Jacobian function."""
    t0 = group.first
    sources = tuple(sym.source(inp) for inp in t0.inputs)
    wrt = tuple(i for i, s in enumerate(sources) if s != "fixed")
    jac = t0.jacobian(sym.structure, wrt) if t0.jacobian is not None else None
    free_order = _free_globals_in_x_order(sym, group)
    outputs = tuple(t.output for t, _ in group.terms)
    placed = placed_jacobian_function(group.function, jac, outputs, sources, free_order,
                                      sym.layout.n_points, t0.cse)
    scales = [sym.scale(t, role) for t, role in group.terms]
    grads = [sym.global_gradient(inp.name) for inp, s in zip(t0.inputs, sources)
             if s == "derived"]
    out = _call(sym, placed, group, scales + grads)
    x_rows = _x_rows(sym, group, sources, free_order)
    blocks = {}
    for k, (t, _) in enumerate(group.terms):
        local = placed.sparsity_out(2 * k + 1)
        jt = ca.sparsity_cast(out[2 * k + 1], _block_sparsity(local, x_rows, sym.layout.n_x))
        blocks[t.name] = (ca.vec(out[2 * k]), jt)
    return blocks
