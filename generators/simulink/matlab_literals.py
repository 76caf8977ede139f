"""MATLAB literal expressions: written exactly, read back by a small recursive-descent parser.

``literal(value)`` prints a number, a 3-vector or a 3x3 matrix (nested lists, row-major) as a
MATLAB expression that reads back the same doubles (``repr`` is the shortest round-trip form).
``evaluate(text)`` reads what a Simulink dialog may hold — numbers, ``[1 0 0; 0 1 0; 0 0 1]``,
``eye(3)``, ``2*eye(3)``, ``zeros/ones(n[,m])``, ``pi``, ``+ - * / ^``, element-wise ``.* ./ .^``,
unary minus, parentheses, transpose — into a ``Matrix``. Nothing is ever handed to ``eval``;
anything else (a workspace variable, an unknown function) raises ``LiteralError``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

from generators.model.config import shown

MAX_LENGTH = 10_000   # characters of one expression
MAX_DEPTH = 50        # nesting of parentheses, brackets and unary operators
MAX_ELEMENTS = 256    # elements, rows or columns of any intermediate matrix (ours have 9)

CONSTANTS = {"pi": math.pi, "Inf": math.inf, "inf": math.inf, "NaN": math.nan, "nan": math.nan,
             "eps": 2.0 ** -52}


class LiteralError(ValueError):
    """An expression that is not a literal we evaluate; the message says why."""


class WorkspaceName(LiteralError):
    """The expression names a MATLAB variable or function whose value is not in the file."""


@dataclass(frozen=True)
class Matrix:
    rows: int
    cols: int
    data: tuple  # row-major

    def at(self, i, j):
        return self.data[i * self.cols + j]

    def nested(self) -> list:
        return [list(self.data[i * self.cols:(i + 1) * self.cols]) for i in range(self.rows)]


def scalar(v: float) -> Matrix:
    return Matrix(1, 1, (float(v),))


def literal(value) -> str:
    """The MATLAB expression for a number, a vector (row) or a matrix given as nested rows."""
    if isinstance(value, (list, tuple)):
        rows = value if value and isinstance(value[0], (list, tuple)) else [value]
        return "[" + "; ".join(" ".join(_number(v) for v in r) for r in rows) + "]"
    return _number(value)


def _number(v) -> str:
    v = float(v)
    if not math.isfinite(v):
        return "NaN" if math.isnan(v) else ("Inf" if v > 0 else "-Inf")
    return repr(v)


# --- tokens -------------------------------------------------------------------------------

# ASCII only, as MATLAB reads numbers: Python's \d would take '١' (ARABIC-INDIC ONE) for 1
_TOKEN = re.compile(r"""
    (?P<space>[ \t]+)
  | (?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_]\w*)
  | (?P<op>\.\*|\./|\.\^|\.'|[-+*/^'()\[\],;\n])
""", re.VERBOSE | re.ASCII)


@dataclass(frozen=True)
class _Token:
    kind: str      # number, name, op, end
    text: str
    spaced: bool   # whitespace before it
    at: int


def _tokens(text: str) -> list:
    out, i, spaced = [], 0, False
    text = text.replace("\r\n", "\n")
    while i < len(text):
        m = _TOKEN.match(text, i)
        if not m:
            raise LiteralError(f"unexpected {text[i]!r} at character {i + 1}")
        if m.lastgroup == "space":
            spaced = True
        else:
            out.append(_Token(m.lastgroup, m.group(), spaced, i))
            spaced = False
        i = m.end()
    out.append(_Token("end", "", spaced, len(text)))
    return out


# --- arithmetic ---------------------------------------------------------------------------

def _check_size(rows, cols):
    """Called before a matrix is built: an empty eye(1e300, 0) would still loop 1e300 times."""
    if rows > MAX_ELEMENTS or cols > MAX_ELEMENTS or rows * cols > MAX_ELEMENTS:
        raise LiteralError(f"a {rows}x{cols} matrix is larger than any parameter of the block")


def _elementwise(a: Matrix, b: Matrix, f, what: str) -> Matrix:
    if a.rows * a.cols == 1:
        return Matrix(b.rows, b.cols, tuple(f(a.data[0], y) for y in b.data))
    if b.rows * b.cols == 1:
        return Matrix(a.rows, a.cols, tuple(f(x, b.data[0]) for x in a.data))
    if (a.rows, a.cols) != (b.rows, b.cols):
        raise LiteralError(f"{what} of a {a.rows}x{a.cols} and a {b.rows}x{b.cols} matrix")
    return Matrix(a.rows, a.cols, tuple(f(x, y) for x, y in zip(a.data, b.data)))


def _divide(x, y):
    if y == 0.0:  # IEEE division, as MATLAB does it: x/0 is +-Inf, 0/0 NaN
        if x == 0.0 or math.isnan(x):
            return math.nan
        return math.copysign(math.inf, x) * math.copysign(1.0, y)
    return x / y


def _power(x, y):
    try:
        return math.pow(x, y)
    except (OverflowError, ValueError):
        raise LiteralError(f"{x!r}^{y!r} is not a finite real number") from None


def _product(a: Matrix, b: Matrix) -> Matrix:
    if a.rows * a.cols == 1 or b.rows * b.cols == 1:
        return _elementwise(a, b, lambda x, y: x * y, "product")
    if a.cols != b.rows:
        raise LiteralError(f"matrix product of a {a.rows}x{a.cols} and a {b.rows}x{b.cols}")
    if a.cols == 0:
        raise LiteralError(f"matrix product of a {a.rows}x0 and a 0x{b.cols} (an empty inner "
                           "dimension) is not evaluated")
    _check_size(a.rows, b.cols)
    data = []
    for i in range(a.rows):
        for j in range(b.cols):
            s = a.at(i, 0) * b.at(0, j)
            for k in range(1, a.cols):
                s += a.at(i, k) * b.at(k, j)
            data.append(s)
    return Matrix(a.rows, b.cols, tuple(data))


def _quotient(a: Matrix, b: Matrix) -> Matrix:
    if b.rows * b.cols != 1:
        raise LiteralError("'/' by a matrix (only division by a number is evaluated)")
    return _elementwise(a, b, _divide, "quotient")


def _matrix_power(a: Matrix, b: Matrix) -> Matrix:
    if a.rows * a.cols != 1 or b.rows * b.cols != 1:
        raise LiteralError("'^' of a matrix (only the element-wise '.^' is evaluated)")
    return _elementwise(a, b, _power, "power")


BINARY = {
    "+": lambda a, b: _elementwise(a, b, lambda x, y: x + y, "sum"),
    "-": lambda a, b: _elementwise(a, b, lambda x, y: x - y, "difference"),
    "*": _product,
    ".*": lambda a, b: _elementwise(a, b, lambda x, y: x * y, "product"),
    "/": _quotient,
    "./": lambda a, b: _elementwise(a, b, _divide, "quotient"),
    "^": _matrix_power,
    ".^": lambda a, b: _elementwise(a, b, _power, "power"),
}


def _transpose(a: Matrix) -> Matrix:
    return Matrix(a.cols, a.rows, tuple(a.at(i, j) for j in range(a.cols) for i in range(a.rows)))


def _concatenate(rows: list) -> Matrix:
    """[a b; c d]: each row side by side (same heights), the rows stacked (same widths)."""
    stacked = []
    for row in rows:
        row = [m for m in row if m.rows * m.cols > 0]  # MATLAB drops [] from concatenation
        if not row:
            continue
        height = row[0].rows
        if any(m.rows != height for m in row):
            raise LiteralError("horizontal concatenation of matrices of different heights")
        width = sum(m.cols for m in row)
        _check_size(height, width)
        data = tuple(m.at(i, j) for i in range(height) for m in row for j in range(m.cols))
        stacked.append(Matrix(height, width, data))
    if not stacked:
        return Matrix(0, 0, ())
    if any(m.cols != stacked[0].cols for m in stacked):
        raise LiteralError("vertical concatenation of rows of different lengths")
    height = sum(m.rows for m in stacked)
    _check_size(height, stacked[0].cols)
    return Matrix(height, stacked[0].cols, tuple(x for m in stacked for x in m.data))


def _size_argument(m: Matrix, fn: str) -> int:
    if m.rows * m.cols != 1 or not float(m.data[0]).is_integer() or m.data[0] < 0:
        raise LiteralError(f"{fn}() takes whole-number sizes")
    return int(m.data[0])


def _filled(fn: str, args: list) -> Matrix:
    if len(args) > 2:
        raise LiteralError(f"{fn}() with {len(args)} arguments")
    sizes = [_size_argument(a, fn) for a in args] or [1]
    rows, cols = (sizes * 2)[:2] if len(sizes) == 1 else sizes
    _check_size(rows, cols)
    if fn == "eye":
        return Matrix(rows, cols, tuple(1.0 if i == j else 0.0
                                        for i in range(rows) for j in range(cols)))
    return Matrix(rows, cols, (1.0 if fn == "ones" else 0.0,) * (rows * cols))


FUNCTIONS = {"eye", "zeros", "ones"}


# --- parser -------------------------------------------------------------------------------

class _Parser:
    """MATLAB precedence, lowest first: + -, then * / .* ./, then unary + -, then ^ .^, then
    postfix transpose. Inside [ ], a space separates elements: [1 -2] is two, [1 - 2] one."""

    def __init__(self, text: str):
        self.tokens = _tokens(text)
        self.i = 0
        self.depth = 0
        self.brackets = []  # True for a [ ] level, False for ( ): whitespace matters in [ ] only

    @property
    def tok(self) -> _Token:
        return self.tokens[self.i]

    def take(self) -> _Token:
        t = self.tokens[self.i]
        self.i += 1
        return t

    def expect(self, text: str) -> None:
        if self.tok.text != text:
            raise LiteralError(f"expected {text!r} at character {self.tok.at + 1}")
        self.i += 1

    def nest(self):
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise LiteralError("nested too deeply")

    def in_brackets(self) -> bool:
        return bool(self.brackets) and self.brackets[-1]

    def element_break(self) -> bool:
        """In [ ], a spaced token that starts a new element ends the current one."""
        t = self.tok
        if not (self.in_brackets() and t.spaced):
            return False
        if t.text in ("+", "-"):
            nxt = self.tokens[self.i + 1]
            return not nxt.spaced
        return t.kind in ("number", "name") or t.text in ("(", "[")

    def parse(self) -> Matrix:
        value = self.additive()
        if self.tok.kind != "end":
            raise LiteralError(f"unexpected {shown(self.tok.text)} at character {self.tok.at + 1}")
        return value

    def additive(self) -> Matrix:
        value = self.multiplicative()
        while self.tok.text in ("+", "-") and not self.element_break():
            op = self.take().text
            value = BINARY[op](value, self.multiplicative())
        return value

    def multiplicative(self) -> Matrix:
        value = self.unary()
        while self.tok.text in ("*", "/", ".*", "./"):
            op = self.take().text
            value = BINARY[op](value, self.unary())
        return value

    def unary(self) -> Matrix:
        if self.tok.text in ("+", "-"):
            return self.signed(self.unary)
        return self.power()

    def signed(self, operand) -> Matrix:
        """A leading + or - applied to what operand() parses next."""
        op = self.take().text
        self.nest()
        value = operand()
        self.depth -= 1
        return value if op == "+" else Matrix(value.rows, value.cols,
                                              tuple(-x for x in value.data))

    def power(self) -> Matrix:
        value = self.postfix()
        while self.tok.text in ("^", ".^"):
            op = self.take().text
            value = BINARY[op](value, self.exponent())
        return value

    def exponent(self) -> Matrix:
        if self.tok.text in ("+", "-"):
            return self.signed(self.exponent)
        return self.postfix()

    def postfix(self) -> Matrix:
        value = self.primary()
        while self.tok.text in ("'", ".'") and not self.tok.spaced:
            self.take()
            value = _transpose(value)
        return value

    def primary(self) -> Matrix:
        t = self.take()
        if t.kind == "number":
            return scalar(float(t.text))
        if t.kind == "name":
            return self.name(t)
        if t.text == "(":
            self.nest()
            self.brackets.append(False)
            value = self.additive()
            self.expect(")")
            self.brackets.pop()
            self.depth -= 1
            return value
        if t.text == "[":
            return self.bracket()
        where = f"at character {t.at + 1}" if t.kind != "end" else "at the end"
        shown = "'" if t.text == "'" else repr(t.text) if t.text else "nothing"
        raise LiteralError(f"unexpected {shown} {where}"
                           + (" (quoted text is not a number)" if t.text == "'" else ""))

    def name(self, t: _Token) -> Matrix:
        if t.text in FUNCTIONS and self.tok.text == "(" and not (self.tok.spaced
                                                              and self.in_brackets()):
            self.take()
            self.nest()
            self.brackets.append(False)
            args = []
            if self.tok.text != ")":
                args.append(self.additive())
                while self.tok.text == ",":
                    self.take()
                    args.append(self.additive())
            self.expect(")")
            self.brackets.pop()
            self.depth -= 1
            return _filled(t.text, args)
        if t.text in FUNCTIONS:
            return _filled(t.text, [])
        if t.text in CONSTANTS:
            return scalar(CONSTANTS[t.text])
        raise WorkspaceName(f"{shown(t.text)} is a MATLAB variable or function; its value is not "
                            "in the model file")

    def bracket(self) -> Matrix:
        self.nest()
        self.brackets.append(True)
        rows, row = [], []
        while True:
            if self.tok.text == "]":
                self.take()
                break
            if self.tok.text in (";", "\n"):
                self.take()
                rows.append(row)
                row = []
                continue
            if self.tok.text == ",":
                self.take()
                continue
            if self.tok.kind == "end":
                raise LiteralError("'[' is never closed")
            row.append(self.additive())
            if self.tok.kind == "end":
                raise LiteralError("'[' is never closed")
            if self.tok.text not in (",", ";", "\n", "]") and not self.element_break():
                raise LiteralError(f"unexpected {shown(self.tok.text)} at character "
                                   f"{self.tok.at + 1}")
        rows.append(row)
        self.brackets.pop()
        self.depth -= 1
        return _concatenate(rows)


def evaluate(text: str) -> Matrix:
    """The value of a MATLAB literal expression; LiteralError says why one cannot be read."""
    text = text.strip()
    if not text:
        raise LiteralError("empty")
    if len(text) > MAX_LENGTH:
        raise LiteralError(f"longer than {MAX_LENGTH} characters")
    return _Parser(text).parse()
