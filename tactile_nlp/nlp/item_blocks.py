"""The terms' rows and Jacobian blocks item by item, as numbers, without the NLP's graph.

A structure-exploiting solver (:mod:`tactile_nlp.estimate.structured_solver`) needs, per
item of every term (a knot, an interval, the shape), the weighted rows and the dense
Jacobian with respect to the item's own variables: the shape (directly, and through c
when c is a function of the shape), its poses and the free global scalars. These are
exactly the placed Jacobian functions of :mod:`tactile_nlp.nlp.assembly` (the SX functions
the NLP's structured Jacobians come from), here ``map``ped over the items and called with
numbers: the functions are small and independent of T, nothing is built in proportion to
the knots but the argument arrays.

What a solver gets (:class:`TermBlocks`): per term its role, its rows (items x rows) and
its Jacobian (items x rows x local columns), and for each local column where it sits in
x (items x local columns).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache

import casadi as ca
import numpy as np

from tactile_nlp.nlp.assembly import (
    dense_jacobian_function,
    group_terms,
    input_source,
    placed_jacobian_function,
)
from tactile_nlp.nlp.compiled import compiled
from tactile_nlp.nlp.functions import SX_OPTIONS
from tactile_nlp.nlp.layout import Layout, ParamField, Structure, global_scalar
from tactile_nlp.nlp.terms import TERMS, GlobalInput, PoseInput, ShapeInput, Term, parameter_fields
from tactile_nlp.nlp.terms import weight_keys as _weight_keys


@dataclass
class TermBlocks:
    """One term at one x: ``rows`` (n, m) weighted rows (cost) or constraint values,
    ``jac`` (n, m, c) d rows / d local variables, ``cols`` (n, c) their indices in x."""

    name: str
    role: str  # "cost" | "constraint"
    rows: np.ndarray
    jac: np.ndarray
    cols: np.ndarray
    mask: np.ndarray | None = None  # (m, c): the entries of jac that are structural nonzeros


@dataclass
class _Group:
    terms: list[tuple[Term, str]]
    inputs: tuple
    sources: tuple[str, ...]
    items: np.ndarray
    function: ca.Function | _Items  # the dense placed Jacobian (over the items)
    values: ca.Function | _Items  # the plain function (the rows only)
    n_rows: list[int]  # rows per item of each term
    n_local: int
    cols: np.ndarray  # (items, local) x indices
    masks: list[np.ndarray]  # per term (rows, local): the structural nonzeros of an item's J


@cache
def _dense_items(placed: ca.Function) -> ca.Function:
    """The placed Jacobian function with one dense output: per term its rows, then its
    J_item^T column-major."""
    args = [ca.SX.sym(placed.name_in(i), placed.sparsity_in(i)) for i in range(placed.n_in())]
    dense = ca.vertcat(*[ca.vec(ca.densify(r)) for r in placed.call(args)])
    return ca.Function(f"{placed.name()}_items", args, [dense], SX_OPTIONS)


CHUNK = 1024  # items per call of a mapped function. A CasADi map over n items holds its
# dense input and output patterns (8 bytes an entry) and its buffer as much again: over the
# 100,000 knots of a long log some 0.6 GB for the item functions, kept as long as the map
# lives; a map over a fixed chunk of items is the same for every T and a few MB.


@lru_cache(maxsize=64)
def _mapped(f: ca.Function, n: int, shared: tuple[int, ...], threads: int) -> ca.Function:
    """f over n items, the inputs ``shared`` given once for all (serial, or on threads)."""
    if threads > 1:
        return f.map(f"map{n}_{f.name()}", "thread", n, list(shared), [],
                     {"max_num_threads": threads})
    return f.map(f"map{n}_{f.name()}", "serial", n, list(shared), [])


@dataclass(frozen=True)
class _Items:
    """A single-item function over n items, called in chunks of :data:`CHUNK` items (the
    inputs ``shared`` given once for all); its outputs are those of one map over the n
    items."""

    f: ca.Function
    n: int
    shared: tuple[int, ...]
    threads: int

    def name(self) -> str:
        return f"items{self.n}_{self.f.name()}"

    def __call__(self, args: list[np.ndarray | float]) -> list[np.ndarray]:
        f, n = self.f, self.n
        size = min(n, CHUNK)
        fm = _mapped(f, size, self.shared, self.threads if size >= 2 * self.threads else 1)
        flat = [np.ascontiguousarray(np.asarray(a, dtype=float).ravel(order="F"))
                for a in args]
        k_in = [0 if i in self.shared else f.nnz_in(i) for i in range(len(flat))]
        for v, k, i in zip(flat, k_in, range(len(flat))):
            if v.size != (k * n if k else f.nnz_in(i)):
                raise ValueError(f"{self.name()}: input {f.name_in(i)} has {v.size} values")
        k_out = [f.nnz_out(j) for j in range(f.n_out())]
        outs = [np.empty(k * n) for k in k_out]
        for a in range(0, n, size):
            b = min(n, a + size)
            part = [v if k == 0 else v[a * k:b * k] for v, k in zip(flat, k_in)]
            if b - a == size:
                _call(fm, part, [o[a * k:b * k] for o, k in zip(outs, k_out)])
                continue
            # the last, shorter chunk: padded with copies of its last item
            pad = size - (b - a)
            part = [v if k == 0 else np.concatenate([v, np.tile(v[-k:], pad)])
                    for v, k in zip(part, k_in)]
            for o, r, k in zip(outs, _call(fm, part), k_out):
                o[a * k:b * k] = r[:(b - a) * k]
        return outs


_BUFFERS: dict[int, tuple] = {}


def _call(f: ca.Function | _Items, args: list[np.ndarray | float],
          outs: list[np.ndarray] | None = None) -> list[np.ndarray]:
    """f on numbers through CasADi's buffer interface: no conversion to and from DM; each
    output as a flat column-major array of its nonzeros (``outs``: into these contiguous
    arrays)."""
    if isinstance(f, _Items):
        return f(args)
    key = id(f)
    if key not in _BUFFERS or _BUFFERS[key][0] is not f:
        _BUFFERS[key] = (f, *f.buffer())  # one buffer a function (it takes 0.6 ms to make)
    _, buf, trigger = _BUFFERS[key]
    keep = []
    for i, a in enumerate(args):
        v = np.ascontiguousarray(np.asarray(a, dtype=float).ravel(order="F"))
        if v.size != f.nnz_in(i):
            raise ValueError(f"{f.name()}: input {f.name_in(i)} has {v.size} values, "
                             f"expects {f.nnz_in(i)}")
        keep.append(v)
        buf.set_arg(i, memoryview(v))
    if outs is None:
        outs = [np.empty(f.nnz_out(j)) for j in range(f.n_out())]
    for j, o in enumerate(outs):
        buf.set_res(j, memoryview(o))
    trigger()
    return outs


class ItemArguments:
    """The numeric arguments of the terms' item functions at (x, p), and any one-item
    function of a group's inputs evaluated over its items (what the posterior's motion
    noise needs: no function over all items is built)."""

    def __init__(self, structure: Structure, terms: tuple[Term, ...] = TERMS) -> None:
        self.structure = structure
        self.layout = Layout.for_structure(structure, parameter_fields(terms),
                                           _weight_keys(terms))

    def _field(self, f: ParamField, p: np.ndarray, items: np.ndarray) -> np.ndarray:
        v = p[self.layout.p_fields[f.name]]
        rows, cols = f.entry_shape(self.structure)
        if f.per is None:
            return v.reshape(cols, rows).T
        return v.reshape(f.count(self.structure), rows * cols).T[:, items]

    def _scale_of(self, g: object, p: np.ndarray) -> float:
        scale = getattr(g, "scale", None)
        if scale is None or scale.name not in self.layout.p_fields:
            return 1.0
        return float(p[self.layout.p_fields[scale.name]][0])

    def arguments(self, inputs: tuple, sources: tuple[str, ...], items: np.ndarray,
                  x: np.ndarray, p: np.ndarray
                  ) -> tuple[list[np.ndarray | float], list[np.ndarray]]:
        """The numeric arguments of a group's item function at (x, p) (per-item ones over
        ``items``), and d value / d shape of each global that is a function of the shape."""
        lay = self.layout
        shape = x[lay.shape_slice].reshape(2, lay.n_points).T
        args: list[np.ndarray | float] = []
        grads: list[np.ndarray] = []
        for inp, src in zip(inputs, sources):
            if isinstance(inp, PoseInput):
                args.append(x[lay.pose_slice].reshape(lay.n_knots, 3).T[:, inp.knot(items)])
            elif isinstance(inp, ShapeInput):
                args.append(shape)
            elif isinstance(inp, GlobalInput):
                gs = global_scalar(inp.name)
                if src == "free":
                    args.append(float(x[lay.global_index(inp.name)]))
                elif src == "derived":
                    fs = gs.of_shape(lay.n_points)
                    sc = self._scale_of(gs, p)
                    args.append(sc * float(fs(shape)))
                    grads.append(sc * np.asarray(
                        dense_jacobian_function(fs, (0,), (0,))(shape)[1]).ravel())
                else:
                    args.append(self._field(gs.parameter, p, np.zeros(1, int)))
            else:
                args.append(self._field(inp, p, items))
        return args, grads

    def call_items(self, f: ca.Function, group: object, x: np.ndarray, p: np.ndarray
                   ) -> list[np.ndarray]:
        """``f``, a one-item function of the inputs of ``group`` (a
        :func:`tactile_nlp.nlp.assembly.group_terms` group of this structure), at (x, p)
        over the group's items, in chunks (:data:`CHUNK`): each output item after item,
        as one map over the items gives it."""
        x, p = np.asarray(x, float).ravel(), np.asarray(p, float).ravel()
        inputs = group.first.inputs
        sources = tuple(input_source(inp, self.structure) for inp in inputs)
        items = np.asarray(group.items, dtype=int)
        args, _ = self.arguments(inputs, sources, items, x, p)
        if group.first.scope.per is None:
            return _call(f, args)
        shared = tuple(i for i, inp in enumerate(inputs)
                       if not (isinstance(inp, PoseInput)
                               or (isinstance(inp, ParamField) and inp.per is not None)))
        return _call(_Items(f, len(items), shared, self.structure.threads), args)


class ItemBlocks(ItemArguments):
    """Numeric evaluation of every active term, item by item (see the module docstring)."""

    def __init__(self, structure: Structure, terms: tuple[Term, ...] = TERMS,
                 compile_c: bool = False) -> None:
        """``compile_c``: evaluate the item functions as compiled C
        (:func:`tactile_nlp.nlp.compiled.compiled`, cached on disk) where a compiler is
        available, else CasADi's interpreter (the same numbers)."""
        super().__init__(structure, terms)
        self.compile_c = compile_c
        self.groups = [self._group(g) for g in group_terms(structure, terms)]

    def _group(self, group: object) -> _Group:
        lay, s = self.layout, self.structure
        t0 = group.first
        sources = tuple(input_source(inp, self.structure) for inp in t0.inputs)
        wrt = tuple(i for i, src in enumerate(sources) if src != "fixed")
        jac = t0.jacobian(s, wrt) if t0.jacobian is not None else None
        free = [i for i, src in enumerate(sources) if src == "free"]
        free_order = tuple(sorted(free, key=lambda i: lay.global_index(t0.inputs[i].name)))
        outputs = tuple(t.output for t, _ in group.terms)
        placed = placed_jacobian_function(group.function, jac, outputs, sources, free_order,
                                          lay.n_points, t0.cse)
        f = _dense_items(placed)
        items = np.asarray(group.items, dtype=int)
        plain = group.function
        if self.compile_c:
            f, plain = compiled(f) or f, compiled(plain) or plain
        # per-item inputs are mapped, the rest (shape, globals, shared fields, the scales
        # and d global / d shape that come after f's inputs) shared by all items
        per_item = tuple(isinstance(inp, PoseInput) or (isinstance(inp, ParamField)
                                                        and inp.per is not None)
                         for inp in t0.inputs)
        if t0.scope.per is not None:
            n = len(items)
            f = _Items(f, n, tuple(i for i in range(f.n_in())
                                   if i >= len(per_item) or not per_item[i]), s.threads)
            plain = _Items(plain, n, tuple(i for i in range(plain.n_in())
                                           if not per_item[i]), s.threads)
        n_rows = [placed.size1_out(2 * k) for k in range(len(group.terms))]
        n_local = placed.size1_out(1)
        cols = [np.broadcast_to(np.arange(2 * lay.n_points), (len(items), 2 * lay.n_points))
                ] if ("shape" in sources or "derived" in sources) else []
        for inp, src in zip(t0.inputs, sources):
            if src == "pose":
                knots = inp.knot(items)
                cols.append(lay.pose_slice.start + 3 * knots[:, None] + np.arange(3)[None, :])
        cols += [np.full((len(items), 1), lay.global_index(t0.inputs[i].name))
                 for i in free_order]
        # int32: half the memory of int64 (about 50 MB at T = 100,000); x has far fewer
        # than 2^31 entries
        cols = (np.hstack(cols) if cols else np.zeros((len(items), 0))).astype(np.int32)
        if cols.shape[1] != n_local:
            raise ValueError(f"term {t0.name}: {cols.shape[1]} local columns, the placed "
                             f"Jacobian has {n_local}")
        masks = [np.asarray(ca.DM(placed.sparsity_out(2 * k + 1), 1)).T != 0
                 for k in range(len(group.terms))]
        return _Group(list(group.terms), t0.inputs, sources, items, f, plain, n_rows, n_local,
                      cols, masks)

    def evaluate(self, x: np.ndarray, p: np.ndarray, jacobians: bool = True
                 ) -> list[TermBlocks]:
        """Every active term's rows and Jacobian blocks at x (see :class:`TermBlocks`);
        ``jacobians=False``: the rows only, from the plain functions (``jac`` is then an
        empty (n, m, 0) array)."""
        lay = self.layout
        x, p = np.asarray(x, float).ravel(), np.asarray(p, float).ravel()
        w = p[lay.p_fields["weights"]]
        sqrt_w = {k: float(np.sqrt(w[i])) for i, k in enumerate(lay.weight_keys)}
        out: list[TermBlocks] = []
        for g in self.groups:
            args, grads = self.arguments(g.inputs, g.sources, g.items, x, p)
            scales = [sqrt_w[t.weight.key] if role == "cost" and t.weight is not None else 1.0
                      for t, role in g.terms]
            n = len(g.items)
            if not jacobians:
                vals = _call(g.values, args)
                for (t, role), sc, m in zip(g.terms, scales, g.n_rows):
                    v = vals[t.output].reshape(n, m) * sc
                    out.append(TermBlocks(t.name, role, v, np.zeros((n, m, 0)), g.cols))
                continue
            # mapped: (values, items) column-major -> items x values
            res = _call(g.function, args + scales + grads)[0].reshape(n, -1)
            start = 0
            for (t, role), m, mask in zip(g.terms, g.n_rows, g.masks):
                rows = res[:, start:start + m]
                start += m
                jt = res[:, start:start + m * g.n_local].reshape(n, m, g.n_local)
                start += m * g.n_local
                out.append(TermBlocks(t.name, role, rows, jt, g.cols, mask))
        return out
