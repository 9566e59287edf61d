"""A CasADi SX function rewritten as SymForce symbolic expressions, operation by operation.

The symforce peer needs its residuals as SymForce expressions, so that SymForce generates the
residual and Jacobian code itself. Writing the terms a second time would be a second copy of
the model; instead the factor kinds' expanded SX functions (the same SX as the NLP's, see
:mod:`tactile_nlp.bench.peers.factors`) are replayed instruction by instruction on SymForce
symbols. Comparisons and ``if_else`` become SymForce's branch-free logic (0/1 expressions), as
SymForce's own code would write them.
"""

from __future__ import annotations

from typing import Any

import casadi as ca


def _ops(sf: Any) -> tuple[dict[int, Any], dict[int, Any]]:
    """CasADi op code -> SymForce function, for unary and binary operations."""
    from symforce import logic

    def asinh(a: Any) -> Any:
        return sf.log(a + sf.sqrt(a * a + 1))

    unary = {
        ca.OP_NEG: lambda a: -a, ca.OP_SQRT: sf.sqrt, ca.OP_SQ: lambda a: a * a,
        ca.OP_TWICE: lambda a: 2 * a, ca.OP_INV: lambda a: 1 / a,
        ca.OP_EXP: sf.exp, ca.OP_LOG: sf.log, ca.OP_SIN: sf.sin, ca.OP_COS: sf.cos,
        ca.OP_TAN: sf.tan, ca.OP_ASIN: sf.asin, ca.OP_ACOS: sf.acos, ca.OP_ATAN: sf.atan,
        ca.OP_TANH: sf.tanh, ca.OP_SINH: sf.sinh, ca.OP_COSH: sf.cosh, ca.OP_FABS: sf.Abs,
        ca.OP_SIGN: sf.sign, ca.OP_ASINH: asinh, ca.OP_NOT: logic.logical_not,
        ca.OP_ASSIGN: lambda a: a,
    }
    binary = {
        ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b,
        ca.OP_MUL: lambda a, b: a * b, ca.OP_DIV: lambda a, b: a / b,
        ca.OP_POW: lambda a, b: a ** b, ca.OP_CONSTPOW: lambda a, b: a ** b,
        ca.OP_ATAN2: sf.atan2, ca.OP_FMIN: sf.Min, ca.OP_FMAX: sf.Max,
        ca.OP_LT: logic.less, ca.OP_LE: logic.less_equal,
        ca.OP_AND: logic.logical_and, ca.OP_OR: logic.logical_or,
        ca.OP_IF_ELSE_ZERO: lambda c, x: c * x,
    }
    return unary, binary


def replay(fn: ca.Function, inputs: list[list[Any]]) -> list[list[Any]]:
    """The outputs of the SX function ``fn`` (nonzeros, column-major) evaluated on
    ``inputs`` (per input, its nonzeros: SymForce symbols or numbers)."""
    import symforce.symbolic as sf

    if not fn.is_a("SXFunction"):
        raise TypeError(f"replay needs an SX function (expand it first), not {fn.class_name()}")
    unary, binary = _ops(sf)
    work: list[Any] = [0] * fn.sz_w()
    outs = [[sf.S(0)] * fn.nnz_out(i) for i in range(fn.n_out())]
    for k in range(fn.n_instructions()):
        op, i_in, i_out = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_INPUT:
            work[i_out[0]] = inputs[i_in[0]][i_in[1]]
        elif op == ca.OP_OUTPUT:
            outs[i_out[0]][i_out[1]] = work[i_in[0]]
        elif op == ca.OP_CONST:
            work[i_out[0]] = sf.S(float(fn.instruction_constant(k)))
        elif op in unary:
            work[i_out[0]] = unary[op](work[i_in[0]])
        elif op in binary:
            work[i_out[0]] = binary[op](work[i_in[0]], work[i_in[1]])
        else:
            raise NotImplementedError(f"CasADi operation {op} has no SymForce counterpart here")
    return outs
