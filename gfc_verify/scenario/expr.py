"""Safe arithmetic expressions in the time ``t``.

Scenario files describe moving obstacles and reference inputs with short
formulas such as ``"-15 - t - sin(0.5*t)"`` (Section 4.1 of the paper).  The
text comes from users, so it is never handed to ``eval``: it is parsed with
:func:`ast.parse` and the tree is walked against a whitelist of node types,
then translated into a small private tree that is evaluated with numpy and
differentiated symbolically.

Grammar::

    expr   := number | "t" | "pi" | "(" expr ")"
            | expr ("+" | "-" | "*" | "/" | "**") expr
            | ("+" | "-") expr
            | ("sin" | "cos" | "exp" | "sqrt") "(" expr ")"

``number`` is decimal: digits with an optional point and an optional exponent
(``2``, ``0.5``, ``.5``, ``1e-3``).  The text is ASCII on one line; before
:func:`ast.parse` sees it, anything Python would read but the grammar does not
list is refused: a ``#`` comment (``"30 # + t"`` would be the constant 30), a
backslash or a line break (continuations), a non-ASCII letter (Python folds
``𝐭`` and fullwidth ``ｓin`` to ``t`` and ``sin``), underscores, hex, octal,
binary and complex literals.

Evaluation follows numpy semantics with floating-point errors suppressed, so
``sqrt(-1)`` gives ``nan`` and ``exp(1000)`` gives ``inf``; the scenario
loader checks finiteness on the simulated time grid.
"""

from __future__ import annotations

import ast
import math
import re
from dataclasses import dataclass, field

import numpy as np

from gfc_verify.guards import quote

__all__ = ["Expr", "ExprError", "MAX_SOURCE_LENGTH", "MAX_DEPTH", "FUNCTIONS", "LIBM_ULPS"]

#: Longest accepted expression text; real formulas are far shorter, and the
#: cap bounds parser work on hostile input.
MAX_SOURCE_LENGTH = 500

#: Deepest accepted nesting of operators and calls, so that the recursive
#: evaluator and differentiator stay far from Python's recursion limit.
MAX_DEPTH = 60

#: The only callable names, each taking exactly one positional argument.
FUNCTIONS = ("sin", "cos", "exp", "sqrt")

_NP_FUNCTIONS = {"sin": np.sin, "cos": np.cos, "exp": np.exp, "sqrt": np.sqrt}
_NP_BINARY = {
    "+": np.add,
    "-": np.subtract,
    "*": np.multiply,
    "/": np.divide,
    "**": np.power,
}
_AST_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
# left-associative operators of one precedence level, which chain without nesting
_CHAINS = {"+": ("+", "-"), "-": ("+", "-"), "*": ("*", "/"), "/": ("*", "/")}

# Readable names for the node types people are most likely to try, so that
# the rejection message says what was rejected rather than an ast class name.
_REJECTED_NODES = {
    ast.Subscript: "subscript",
    ast.Compare: "comparison",
    ast.BoolOp: "boolean operator",
    ast.Lambda: "lambda",
    ast.IfExp: "conditional expression",
    ast.List: "list",
    ast.Tuple: "tuple",
    ast.Set: "set",
    ast.Dict: "dict",
    ast.ListComp: "comprehension",
    ast.SetComp: "comprehension",
    ast.DictComp: "comprehension",
    ast.GeneratorExp: "generator expression",
    ast.JoinedStr: "f-string",
    ast.NamedExpr: "assignment expression",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
}


class ExprError(ValueError):
    """An expression text that is not in the whitelisted grammar."""


# --- private expression tree -------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Num:
    value: float


@dataclass(frozen=True, slots=True)
class _T:
    pass


@dataclass(frozen=True, slots=True)
class _Pi:
    pass


@dataclass(frozen=True, slots=True)
class _Neg:
    arg: _Node


@dataclass(frozen=True, slots=True)
class _Bin:
    op: str
    left: _Node
    right: _Node


@dataclass(frozen=True, slots=True)
class _Call:
    fn: str
    arg: _Node


_Node = _Num | _T | _Pi | _Neg | _Bin | _Call

_ZERO = _Num(0.0)
_ONE = _Num(1.0)


def _has_t(node: _Node) -> bool:
    if isinstance(node, _T):
        return True
    if isinstance(node, _Neg | _Call):
        return _has_t(node.arg)
    if isinstance(node, _Bin):
        return _has_t(node.left) or _has_t(node.right)
    return False


def _evaluate(node: _Node, t: np.ndarray) -> np.ndarray | float:
    if isinstance(node, _Num):
        return node.value
    if isinstance(node, _T):
        return t
    if isinstance(node, _Pi):
        return np.pi
    if isinstance(node, _Neg):
        return np.negative(_evaluate(node.arg, t))
    if isinstance(node, _Bin):
        return _NP_BINARY[node.op](_evaluate(node.left, t), _evaluate(node.right, t))
    return _NP_FUNCTIONS[node.fn](_evaluate(node.arg, t))


# --- interval enclosure ----------------------------------------------------------

#: Units in the last place by which :meth:`Expr.enclose` widens every result of
#: ``sin cos exp sqrt``: the C library's error bound for them (glibc documents
#: at most 1 ulp for these four on x86-64; ``sqrt`` is correctly rounded by
#: IEEE 754), doubled.  ``+ - * /`` are correctly rounded, so one step outward
#: after each of them encloses the exact value.
LIBM_ULPS = 2

_Interval = tuple[np.ndarray, np.ndarray]
_ENTIRE = (-np.inf, np.inf)


def _down(x: np.ndarray, ulps: int = 1) -> np.ndarray:
    for _ in range(ulps):
        x = np.nextafter(x, -np.inf)
    return x


def _up(x: np.ndarray, ulps: int = 1) -> np.ndarray:
    for _ in range(ulps):
        x = np.nextafter(x, np.inf)
    return x


def _sanitise(lo: np.ndarray, hi: np.ndarray) -> _Interval:
    """An undefined bound (nan: inf - inf, 0 * inf, outside a domain) becomes unbounded."""
    bad = np.isnan(lo) | np.isnan(hi)
    return np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi)


def _i_mul(a: _Interval, b: _Interval) -> _Interval:
    products = np.stack([a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]])
    # 0 * inf is nan; the product of a zero bound with an unbounded one is unbounded
    return _sanitise(_down(np.min(products, axis=0)), _up(np.max(products, axis=0)))


def _i_div(a: _Interval, b: _Interval) -> _Interval:
    spans_zero = (b[0] <= 0) & (b[1] >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        recip = (_down(1.0 / b[1]), _up(1.0 / b[0]))
    lo, hi = _i_mul(a, recip)
    return np.where(spans_zero, -np.inf, lo), np.where(spans_zero, np.inf, hi)


def _i_monotone(fn, x: _Interval) -> _Interval:
    """An increasing function of the C library, widened by :data:`LIBM_ULPS`."""
    return _sanitise(_down(fn(x[0]), LIBM_ULPS), _up(fn(x[1]), LIBM_ULPS))


def _i_sin(x: _Interval, shift: float) -> _Interval:
    """sin(x + shift) over x (shift pi/2 gives cos), with its extrema inside the interval.

    A maximum of sin lies at pi/2 + 2 pi n: the interval contains one when the
    least such point >= lo is <= hi.  The test runs on the interval widened by
    a relative 1e-12, so that the rounding of the test itself can only add an
    extremum (a wider, still valid enclosure), never lose one.
    """
    lo, hi = x[0] + shift, x[1] + shift
    slack = 1e-12 * (1.0 + np.maximum(np.abs(lo), np.abs(hi)))
    wlo, whi = lo - slack, hi + slack
    two_pi = 2.0 * np.pi
    has_max = np.ceil((wlo - np.pi / 2) / two_pi) * two_pi + np.pi / 2 <= whi
    has_min = np.ceil((wlo + np.pi / 2) / two_pi) * two_pi - np.pi / 2 <= whi
    s_lo, s_hi = np.sin(lo), np.sin(hi)
    out_lo = np.where(has_min, -1.0, _down(np.minimum(s_lo, s_hi), LIBM_ULPS) - slack)
    out_hi = np.where(has_max, 1.0, _up(np.maximum(s_lo, s_hi), LIBM_ULPS) + slack)
    whole = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo >= two_pi)
    return (np.where(whole, -1.0, np.maximum(out_lo, -1.0)),
            np.where(whole, 1.0, np.minimum(out_hi, 1.0)))


def _i_pow(a: _Interval, b: _Interval) -> _Interval:
    """a ** b: integer exponents on any base, any exponent on a positive base."""
    point = b[0] == b[1]
    n = b[0]
    integer = point & (np.floor(n) == n) & (np.abs(n) <= 1024)
    # integer exponent n: |a|**n is monotone in |a|, the sign follows a when n is odd
    amag_lo = np.where((a[0] <= 0) & (a[1] >= 0), 0.0, np.minimum(np.abs(a[0]), np.abs(a[1])))
    amag_hi = np.maximum(np.abs(a[0]), np.abs(a[1]))
    ip = _i_monotone(lambda v: np.power(v, np.abs(n)), (amag_lo, amag_hi))
    odd = integer & (np.mod(n, 2) == 1)
    # odd n: increasing over the whole line
    odd_lo = np.where(a[0] < 0, -_up(np.power(-a[0], np.abs(n)), LIBM_ULPS),
                      _down(np.power(a[0], np.abs(n)), LIBM_ULPS))
    odd_hi = np.where(a[1] < 0, -_down(np.power(-a[1], np.abs(n)), LIBM_ULPS),
                      _up(np.power(a[1], np.abs(n)), LIBM_ULPS))
    int_lo, int_hi = np.where(odd, odd_lo, ip[0]), np.where(odd, odd_hi, ip[1])
    neg = integer & (n < 0)
    if np.any(neg):
        r = _i_div((np.ones_like(int_lo), np.ones_like(int_hi)), (int_lo, int_hi))
        int_lo, int_hi = np.where(neg, r[0], int_lo), np.where(neg, r[1], int_hi)
    # a > 0: a**b is monotone in each argument, so its extremes are at the corners
    corners = np.stack([np.power(a[0], b[0]), np.power(a[0], b[1]),
                        np.power(a[1], b[0]), np.power(a[1], b[1])])
    pos_lo = _down(np.min(corners, axis=0), LIBM_ULPS)
    pos_hi = _up(np.max(corners, axis=0), LIBM_ULPS)
    positive = a[0] > 0
    lo = np.where(integer, int_lo, np.where(positive, pos_lo, -np.inf))
    hi = np.where(integer, int_hi, np.where(positive, pos_hi, np.inf))
    return _sanitise(lo, hi)


def _enclose(node: _Node, x: _Interval) -> _Interval:
    if isinstance(node, _Num):
        v = np.full_like(x[0], node.value)
        return v, v.copy()
    if isinstance(node, _T):
        return x
    if isinstance(node, _Pi):
        return np.full_like(x[0], _down(np.pi)), np.full_like(x[0], _up(np.pi))
    if isinstance(node, _Neg):
        lo, hi = _enclose(node.arg, x)
        return -hi, -lo
    if isinstance(node, _Call):
        a = _enclose(node.arg, x)
        if node.fn == "exp":
            return _i_monotone(np.exp, a)
        if node.fn == "sqrt":
            defined = a[1] >= 0
            lo, hi = _i_monotone(np.sqrt, (np.maximum(a[0], 0.0), np.maximum(a[1], 0.0)))
            return (np.where(defined, np.maximum(lo, 0.0), -np.inf),
                    np.where(defined, hi, np.inf))
        return _i_sin(a, 0.0 if node.fn == "sin" else np.pi / 2)
    a, b = _enclose(node.left, x), _enclose(node.right, x)
    if node.op == "+":
        return _sanitise(_down(a[0] + b[0]), _up(a[1] + b[1]))
    if node.op == "-":
        return _sanitise(_down(a[0] - b[1]), _up(a[1] - b[0]))
    if node.op == "*":
        return _i_mul(a, b)
    if node.op == "/":
        return _i_div(a, b)
    return _i_pow(a, b)


# --- translation from the Python ast, with the whitelist ----------------------


def _constant(value: object) -> _Num:
    # bool is a subclass of int, so it must be refused before the int test.
    if isinstance(value, bool):
        raise ExprError(f"boolean constant {quote(repr(value))} is not allowed")
    if isinstance(value, complex):
        raise ExprError(f"complex number {quote(repr(value))} is not allowed")
    if isinstance(value, str | bytes):
        raise ExprError(f"string constant {quote(repr(value))} is not allowed")
    if not isinstance(value, int | float):
        raise ExprError(f"constant {quote(repr(value))} is not allowed")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise ExprError(f"non-finite constant {quote(repr(value))} is not allowed")
    return _Num(number)


def _translate(node: ast.AST, depth: int) -> _Node:
    if depth > MAX_DEPTH:
        raise ExprError(f"expression is nested more than {MAX_DEPTH} levels deep")
    if isinstance(node, ast.Constant):
        return _constant(node.value)
    if isinstance(node, ast.Name):
        if node.id == "t":
            return _T()
        if node.id == "pi":
            return _Pi()
        if node.id in FUNCTIONS:
            raise ExprError(f"function {quote(node.id)} must be called with one argument")
        raise ExprError(f"unknown name {quote(node.id)} (allowed names: t, pi)")
    if isinstance(node, ast.UnaryOp):
        operand = _translate(node.operand, depth + 1)
        if isinstance(node.op, ast.USub):
            return _Neg(operand)
        if isinstance(node.op, ast.UAdd):
            # unary plus is the identity on floats, so it leaves no node
            return operand
        raise ExprError(f"unary operator {type(node.op).__name__!r} is not allowed")
    if isinstance(node, ast.BinOp):
        op = _AST_BINARY.get(type(node.op))
        if op is None:
            raise ExprError(
                f"binary operator {type(node.op).__name__!r} is not allowed "
                "(allowed: + - * / **)"
            )
        # a flat chain a*b*c*... is a left-leaning tree as deep as it is long; its
        # links do not count as nesting (evaluation stays far from the recursion
        # limit: MAX_SOURCE_LENGTH bounds the chain to ~250 links)
        chained = isinstance(node.left, ast.BinOp) and (
            _AST_BINARY.get(type(node.left.op)) in _CHAINS.get(op, ())
        )
        left = _translate(node.left, depth if chained else depth + 1)
        return _Bin(op, left, _translate(node.right, depth + 1))
    if isinstance(node, ast.Call):
        return _translate_call(node, depth)
    if isinstance(node, ast.Attribute):
        raise ExprError(f"attribute access {quote('.' + node.attr)} is not allowed")
    description = _REJECTED_NODES.get(type(node), f"{type(node).__name__} syntax")
    raise ExprError(f"{description} is not allowed")


def _translate_call(node: ast.Call, depth: int) -> _Call:
    if isinstance(node.func, ast.Attribute):
        raise ExprError(
            f"attribute access {quote('.' + node.func.attr)} is not allowed "
            f"(callable functions: {', '.join(FUNCTIONS)})"
        )
    if not isinstance(node.func, ast.Name):
        raise ExprError(f"only calls of {', '.join(FUNCTIONS)} are allowed")
    name = node.func.id
    if name not in FUNCTIONS:
        raise ExprError(
            f"call of unknown function {quote(name)} (allowed: {', '.join(FUNCTIONS)})"
        )
    if node.keywords:
        raise ExprError(f"{name}() takes no keyword arguments")
    if len(node.args) != 1 or isinstance(node.args[0], ast.Starred):
        raise ExprError(f"{name}() takes exactly one argument, got {len(node.args)}")
    return _Call(name, _translate(node.args[0], depth + 1))


# a run of characters Python would read as one numeric literal (or try to)
_NUMBER_RUN = re.compile(r"(?<![A-Za-z0-9_])\.?[0-9](?:[0-9A-Za-z_.]|(?<=[eE])[+-])*")
_DECIMAL = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def _check_lexicon(source: str) -> None:
    """Refuse text outside the grammar's characters and number forms, before parsing.

    ``ast.parse`` reads all of Python's lexicon, larger than the grammar: comments hide
    the rest of a text, NFKC folding turns look-alike letters into names, and
    ``1_000``, ``0x10`` are numbers to it.  The checks are on the text as written.
    """
    for column, char in enumerate(source, start=1):
        if not char.isascii():
            raise ExprError(f"character {quote(char)} (U+{ord(char):04X}) at column {column} "
                            "is not ASCII: expressions are written in ASCII (a look-alike of "
                            "t or sin is not accepted)")
        if char == "#":
            raise ExprError(f"'#' at column {column}: comments are not part of the grammar "
                            "(the text after it would be ignored)")
        if char == "\\":
            raise ExprError(f"backslash at column {column} is not part of the grammar (no "
                            "line continuations or escapes)")
        if char in "\n\r":
            raise ExprError(f"line break at column {column}: an expression is one line")
        if not char.isprintable() and char != "\t":
            raise ExprError(f"invalid character {quote(char)} at column {column}")
    for match in _NUMBER_RUN.finditer(source):
        if _DECIMAL.fullmatch(match.group()) is None:
            raise ExprError(f"number {quote(match.group())} at column {match.start() + 1} is "
                            "not in the grammar: decimal digits with an optional point and "
                            "exponent (no underscores, no hex, octal or binary prefixes, no "
                            "complex j suffix)")


def _near(source: str, column: int | None) -> str:
    """`` near '...x...'``: a few characters around a 1-based column, for long texts."""
    if not column or len(source) <= 60:
        return ""
    lo = max(0, column - 20)
    return f" near {quote(source[lo:column + 20])}"


def _parse_tree(source: str) -> _Node:
    if not source.strip():
        raise ExprError("empty expression")
    if len(source) > MAX_SOURCE_LENGTH:
        raise ExprError(
            f"expression is {len(source)} characters long, more than {MAX_SOURCE_LENGTH}"
        )
    _check_lexicon(source)
    try:
        # strip: ast rejects leading blanks as an indentation error
        tree = ast.parse(source.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExprError(f"invalid syntax: {exc.msg} at column {exc.offset}"
                        f"{_near(source.strip(), exc.offset)}") from None
    except ValueError as exc:  # e.g. NUL characters
        raise ExprError(f"invalid expression text: {exc}") from None
    return _translate(tree.body, 0)


# --- printing (used for derivatives, whose text is generated) -----------------

_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2, "**": 4}
_UNARY_PRECEDENCE = 3
_ATOM_PRECEDENCE = 5


def _precedence(node: _Node) -> int:
    if isinstance(node, _Bin):
        return _PRECEDENCE[node.op]
    if isinstance(node, _Neg):
        return _UNARY_PRECEDENCE
    if isinstance(node, _Num) and math.copysign(1.0, node.value) < 0:
        return _UNARY_PRECEDENCE  # "-2.0" reads back as a unary minus
    return _ATOM_PRECEDENCE


def _wrap(node: _Node, needs_parens: bool) -> str:
    text = _print(node)
    return f"({text})" if needs_parens else text


def _print(node: _Node) -> str:
    if isinstance(node, _Num):
        return repr(node.value)
    if isinstance(node, _T):
        return "t"
    if isinstance(node, _Pi):
        return "pi"
    if isinstance(node, _Neg):
        return "-" + _wrap(node.arg, _precedence(node.arg) < _UNARY_PRECEDENCE)
    if isinstance(node, _Call):
        return f"{node.fn}({_print(node.arg)})"
    prec = _PRECEDENCE[node.op]
    if node.op == "**":
        # right-associative; its left operand binds tighter than unary minus,
        # its right operand may be a bare unary expression (2**-t)
        left = _wrap(node.left, _precedence(node.left) <= prec)
        right = _wrap(node.right, _precedence(node.right) < _UNARY_PRECEDENCE)
    else:
        # left-associative: keep the original grouping on the right so that
        # the printed text re-parses to the same tree, rounding included
        left = _wrap(node.left, _precedence(node.left) < prec)
        right = _wrap(node.right, _precedence(node.right) <= prec)
    return f"{left} {node.op} {right}"


# --- symbolic differentiation --------------------------------------------------


def _fold(op: str, a: float, b: float) -> _Num | None:
    with np.errstate(all="ignore"):
        value = float(_NP_BINARY[op](a, b))
    return _Num(value) if math.isfinite(value) else None


def _add(a: _Node, b: _Node) -> _Node:
    if a == _ZERO:
        return b
    if b == _ZERO:
        return a
    if isinstance(a, _Num) and isinstance(b, _Num):
        return _fold("+", a.value, b.value) or _Bin("+", a, b)
    return _Bin("+", a, b)


def _neg(a: _Node) -> _Node:
    if isinstance(a, _Num):
        return _Num(-a.value)
    if isinstance(a, _Neg):
        return a.arg
    return _Neg(a)


def _sub(a: _Node, b: _Node) -> _Node:
    if b == _ZERO:
        return a
    if a == _ZERO:
        return _neg(b)
    if isinstance(a, _Num) and isinstance(b, _Num):
        return _fold("-", a.value, b.value) or _Bin("-", a, b)
    return _Bin("-", a, b)


def _mul(a: _Node, b: _Node) -> _Node:
    if a == _ZERO or b == _ZERO:
        return _ZERO
    if a == _ONE:
        return b
    if b == _ONE:
        return a
    if isinstance(a, _Num) and isinstance(b, _Num):
        return _fold("*", a.value, b.value) or _Bin("*", a, b)
    return _Bin("*", a, b)


def _div(a: _Node, b: _Node) -> _Node:
    if a == _ZERO:
        return _ZERO
    if b == _ONE:
        return a
    return _Bin("/", a, b)


def _pow(a: _Node, b: _Node) -> _Node:
    if b == _ONE:
        return a
    return _Bin("**", a, b)


def _derive(node: _Node) -> _Node:
    if isinstance(node, _Num | _Pi):
        return _ZERO
    if isinstance(node, _T):
        return _ONE
    if isinstance(node, _Neg):
        return _neg(_derive(node.arg))
    if isinstance(node, _Call):
        return _mul(_derive_call(node), _derive(node.arg))
    a, b = node.left, node.right
    da, db = _derive(a), _derive(b)
    if node.op == "+":
        return _add(da, db)
    if node.op == "-":
        return _sub(da, db)
    if node.op == "*":
        return _add(_mul(da, b), _mul(a, db))
    if node.op == "/":
        if db == _ZERO:
            return _div(da, b)
        return _div(_sub(_mul(da, b), _mul(a, db)), _pow(b, _Num(2.0)))
    return _derive_pow(a, b, da, db)


def _derive_call(node: _Call) -> _Node:
    """Derivative of the outer function, evaluated at the argument."""
    if node.fn == "sin":
        return _Call("cos", node.arg)
    if node.fn == "cos":
        return _neg(_Call("sin", node.arg))
    if node.fn == "exp":
        return node
    return _div(_Num(0.5), node)  # d sqrt(u)/du = 1 / (2 sqrt(u))


def _derive_pow(a: _Node, b: _Node, da: _Node, db: _Node) -> _Node:
    if db == _ZERO:
        # power rule; b has no t, so b - 1 is also constant
        exponent = _sub(b, _ONE)
        return _mul(_mul(b, _pow(a, exponent)), da)
    if da == _ZERO:
        # d c**u / dt = c**u * log(c) * u'; log is outside the grammar, but c
        # is a constant, so log(c) is a plain number
        with np.errstate(all="ignore"):
            base = float(_evaluate(a, np.zeros(())))
        if base > 0 and math.isfinite(base):
            return _mul(_mul(_Bin("**", a, b), _Num(math.log(base))), db)
        raise ExprError(
            f"cannot differentiate {quote(_print(_Bin('**', a, b)))}: a power with t in the "
            "exponent needs a positive constant base"
        )
    raise ExprError(
        f"cannot differentiate {quote(_print(_Bin('**', a, b)))}: t in both base and "
        "exponent needs log(), which is outside the grammar; rewrite it"
    )


# --- the public class ----------------------------------------------------------


@dataclass(frozen=True)
class Expr:
    """A validated expression in ``t``, evaluated with numpy.

    Parameters
    ----------
    source : str
        The expression text.  Two expressions are equal iff their texts are.
        Prefer :meth:`parse`, which also accepts numbers.

    Raises
    ------
    ExprError
        If ``source`` is not in the whitelisted grammar.

    Examples
    --------
    >>> e = Expr.parse("-15 - t - sin(0.5*t)")
    >>> float(e(0.0))
    -15.0
    >>> e.derivative().source
    '-1.0 - cos(0.5 * t) * 0.5'
    """

    source: str
    _tree: _Node = field(init=False, compare=False, hash=False, repr=False)
    _constant: bool = field(init=False, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.source, str):
            raise ExprError(f"expression source must be a string, got {quote(repr(self.source))}")
        # frozen dataclass: the compiled form is filled in once, here
        self._set_tree(_parse_tree(self.source))

    def _set_tree(self, tree: _Node) -> None:
        object.__setattr__(self, "_tree", tree)
        object.__setattr__(self, "_constant", not _has_t(tree))

    @classmethod
    def _from_tree(cls, tree: _Node) -> Expr:
        # generated trees skip re-parsing, and with it the length limit meant
        # for user text: a derivative may legitimately be longer
        expr = cls.__new__(cls)
        object.__setattr__(expr, "source", _print(tree))
        expr._set_tree(tree)
        return expr

    @classmethod
    def parse(cls, text: str | int | float) -> Expr:
        """Build an expression from text or a number.

        Parameters
        ----------
        text : str, int or float
            Expression text, or a number, which becomes a constant expression
            whose ``source`` is its ``repr``.

        Returns
        -------
        Expr

        Raises
        ------
        ExprError
            For text outside the grammar, booleans, non-finite numbers and
            any other type.
        """
        if isinstance(text, str):
            return cls(text)
        if isinstance(text, bool):
            raise ExprError(f"boolean {quote(repr(text))} is not a number or an expression")
        if isinstance(text, int):
            return cls(repr(int(text)))
        if isinstance(text, float):
            if not math.isfinite(text):
                raise ExprError(f"non-finite constant {quote(repr(text))} is not allowed")
            # float(): numpy scalars repr as "np.float64(...)", not as a number
            return cls(repr(float(text)))
        raise ExprError(
            f"expected a number or an expression string, got {type(text).__name__}"
        )

    @property
    def size(self) -> int:
        """Nodes of the expression tree, a shared subtree counted each time it occurs: what
        one evaluation visits (the derivative of an n-factor product has ~n^2)."""
        count, stack = 0, [self._tree]
        while stack:
            node = stack.pop()
            count += 1
            if isinstance(node, _Neg | _Call):
                stack.append(node.arg)
            elif isinstance(node, _Bin):
                stack.extend((node.left, node.right))
        return count

    @property
    def is_constant(self) -> bool:
        """True when ``t`` does not occur in the expression."""
        return self._constant

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """Evaluate at time(s) ``t``.

        Parameters
        ----------
        t : float or numpy.ndarray
            Time in seconds.

        Returns
        -------
        numpy.ndarray
            Float array of ``t``'s shape (0-d for a scalar ``t``); ``nan`` or
            ``inf`` where the value is undefined or overflows.
        """
        t = np.asarray(t, dtype=float)
        with np.errstate(all="ignore"):
            value = _evaluate(self._tree, t)
        return np.broadcast_to(np.asarray(value, dtype=float), t.shape).copy()

    def enclose(self, lo: np.ndarray | float, hi: np.ndarray | float) -> _Interval:
        """Rigorous bounds of the expression over the time intervals ``[lo, hi]``.

        Interval arithmetic on the expression tree: every operation returns
        an interval containing the exact value for every ``t`` in its input
        interval, rounded outwards (``+ - * /`` by one ulp, ``sin cos exp
        sqrt`` by :data:`LIBM_ULPS`).  Where the expression is undefined or
        unbounded on part of the interval (a division by an interval
        containing 0, ``sqrt`` of a negative part, a negative base under a
        non-integer power) the bound is ``-inf`` / ``inf``: never too tight.

        Parameters
        ----------
        lo, hi : float or numpy.ndarray
            Interval end points (broadcast together), ``lo <= hi``.

        Returns
        -------
        tuple of numpy.ndarray
            ``(lower, upper)``, float arrays of the broadcast shape.
        """
        lo, hi = np.broadcast_arrays(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        with np.errstate(all="ignore"):
            low, high = _enclose(self._tree, (lo.astype(float), hi.astype(float)))
        shape = lo.shape
        return (np.broadcast_to(np.asarray(low, dtype=float), shape).copy(),
                np.broadcast_to(np.asarray(high, dtype=float), shape).copy())

    def derivative(self) -> Expr:
        """Exact symbolic derivative with respect to ``t``.

        Returns
        -------
        Expr
            The derivative, lightly simplified; its ``source`` parses back to
            an equal-valued expression (when within :data:`MAX_SOURCE_LENGTH`).

        Raises
        ------
        ExprError
            For a power whose exponent contains ``t`` and whose base is not a
            positive constant: its derivative needs ``log``.
        """
        return Expr._from_tree(_derive(self._tree))
