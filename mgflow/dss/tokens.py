"""The tokens of one OpenDSS command line, split as OpenDSS's own parser splits them.

OpenDSS's parser (ParserDel) reads a line as a sequence of ``name=value`` or bare ``value``
parameters. Delimiters are ``,`` and ``=``, white space is blank and tab, a token that begins with
one of ``( " ' [ {`` runs to the matching closer (no nesting) and is "quoted", and ``!`` or ``//``
end the line outside a quoted token. A quoted token read as a number is in-line RPN math
(``(8 1000 /)``); arrays split their token again, with ``|`` ending a matrix row. This module
keeps those rules and nothing of the circuit.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

_DELIMS = ",="
_WHITE = " \t"
_BEGIN_QUOTES = "(\"'[{"
_END_QUOTES = ")\"']}"
_ROW_END = "|"
_COMMENT = "!"

# Pascal's Val for a real: optional sign, digits with an optional point (or a point and digits),
# optional exponent; nothing before or after (Python's float would also take "inf", "1_0").
_REAL = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_RPN_STACK = 10
# OpenDSS's RPN calculator converts degrees with this rounded pi, not math.pi.
_DEG_TO_RAD = 3.14159265359 / 180.0
_RAD_TO_DEG = 1.0 / _DEG_TO_RAD  # a rounding of its own, as OpenDSS's


class TokenError(ValueError):
    """A token that is not what its property expects; the reader adds file, line and key."""


@dataclass(frozen=True)
class Token:
    """One parameter of a command: its name before ``=`` ('' when positional) and its value."""

    name: str
    text: str
    quoted: bool


class _Scanner:
    """A cursor over one buffer, OpenDSS's GetToken with its 'last delimiter' state."""

    def __init__(self, text: str, delims: str = _DELIMS) -> None:
        self.buf = text + " "  # OpenDSS pads so that the last token ends on white space
        self.pos = 0
        self.delims = delims
        self.last = " "
        self.skip_white()

    def skip_white(self) -> None:
        while self.pos < len(self.buf) - 1 and self.buf[self.pos] in _WHITE:
            self.pos += 1

    def _is_comment(self, i: int) -> bool:
        ch = self.buf[i]
        return ch == _COMMENT or (ch == "/" and i + 1 < len(self.buf) and self.buf[i + 1] == "/")

    def _stops(self, i: int) -> bool:
        if self._is_comment(i):
            self.last = _COMMENT
            return True
        ch = self.buf[i]
        if ch in self.delims:
            self.last = ch
            return True
        if ch in _WHITE:
            self.last = " "
            return True
        return False

    def at_end(self) -> bool:
        return self.pos >= len(self.buf)

    def token(self) -> tuple[str, bool]:
        """The next token and whether it was quoted; '' at the end of the buffer."""
        end = len(self.buf) - 1
        if self.pos > end:
            return "", False
        quoted = False
        q = _BEGIN_QUOTES.find(self.buf[self.pos])
        if q >= 0:
            self.pos += 1
            start = self.pos
            while self.pos < end and self.buf[self.pos] != _END_QUOTES[q]:
                self.pos += 1
            text = self.buf[start : self.pos]
            if self.pos < end:
                self.pos += 1
            quoted = True
        else:
            start = self.pos
            while self.pos < end and not self._stops(self.pos):
                self.pos += 1
            text = self.buf[start : self.pos]
        if self.last == _COMMENT:
            self.pos = len(self.buf)
            return text, quoted
        if self.last == " ":
            self.skip_white()
        if self.pos < len(self.buf) and self.buf[self.pos] in self.delims:
            self.last = self.buf[self.pos]
            self.pos += 1
        self.skip_white()
        return text, quoted


def parameters(line: str) -> list[Token]:
    """The parameters of a command line in order, up to the first empty value (where OpenDSS's
    edit loops stop) or a comment."""
    scan = _Scanner(line)
    out: list[Token] = []
    while not scan.at_end():
        scan.last = " "
        text, quoted = scan.token()
        name = ""
        if scan.last == "=":
            name = text
            text, quoted = scan.token()
        if text == "":
            break
        out.append(Token(name, text, quoted))
    return out


def real(tok: Token) -> float:
    """A number: a plain real, or in-line RPN math when the token was quoted."""
    if tok.quoted:
        return rpn(tok.text)
    return _plain_real(tok.text)


def _plain_real(text: str) -> float:
    if not _REAL.fullmatch(text):
        raise TokenError(f'a number was expected, not "{text}"')
    return float(text)


def integer(tok: Token) -> int:
    """An integer; a real is rounded as OpenDSS rounds it (half to even)."""
    value = real(tok)
    if not math.isfinite(value):
        raise TokenError(f'an integer was expected, not "{tok.text}"')
    return round(value)


_UNARY: dict[str, Callable[[float], float]] = {
    "sqrt": math.sqrt,
    "sqr": lambda v: v * v,
    "sin": lambda v: math.sin(_DEG_TO_RAD * v),
    "cos": lambda v: math.cos(_DEG_TO_RAD * v),
    "tan": lambda v: math.tan(_DEG_TO_RAD * v),
    "asin": lambda v: _RAD_TO_DEG * math.asin(v),
    "acos": lambda v: _RAD_TO_DEG * math.acos(v),
    "atan": lambda v: _RAD_TO_DEG * math.atan(v),
    "ln": lambda v: -math.inf if v == 0 else math.log(v),
    "log10": lambda v: -math.inf if v == 0 else math.log10(v),
    "exp": math.exp,
    "inv": lambda v: 1.0 / v,
}
_BINARY: dict[str, Callable[[float, float], float]] = {
    "+": lambda y, x: y + x,
    "-": lambda y, x: y - x,
    "*": lambda y, x: y * x,
    "/": lambda y, x: y / x,
    "^": lambda y, x: math.inf if y == 0 and x < 0 else math.pow(y, x),
    "atan2": lambda y, x: _RAD_TO_DEG * math.atan2(y, x),
}


def rpn(text: str) -> float:
    """OpenDSS's in-line RPN calculator: numbers are pushed, operators act on X (and Y); the
    result is X. A fixed stack of ten registers, zero-filled, as OpenDSS's. Steps follow IEEE
    arithmetic as OpenDSS's do (0/0 is NaN and a later number may push it away); a result that
    is not finite is refused."""
    stack = [0.0] * _RPN_STACK
    scan = _Scanner(text)
    while True:
        item, _ = scan.token()
        if item == "":
            break
        _rpn_step(stack, item)
    if not math.isfinite(stack[0]):
        raise TokenError(f'in-line math "{text}" gives {stack[0]}')
    return stack[0]


def _ieee(f: Callable[[], float], y: float, x: float) -> float:
    """f() where it is defined; else IEEE's answer: NaN, or an infinity for a division by zero
    or an overflow."""
    try:
        return f()
    except ZeroDivisionError:
        return math.nan if y == 0 or math.isnan(y) else math.copysign(math.inf, y) * math.copysign(1.0, x)
    except OverflowError:
        return math.inf
    except ValueError:
        return math.nan


def _rpn_step(stack: list[float], item: str) -> None:
    if _REAL.fullmatch(item):
        stack[1:] = stack[:-1]
        stack[0] = float(item)
        return
    op = item.lower()
    x, y = stack[0], stack[1]
    if op == "pi":
        stack[1:] = stack[:-1]
        stack[0] = math.pi
    elif op == "swap":
        stack[0], stack[1] = y, x
    elif op == "rollup":
        stack[1:] = stack[:-1]
    elif op == "rolldn":
        stack[:-1] = stack[1:]
    elif op in _UNARY:
        stack[0] = _ieee(lambda: _UNARY[op](x), 1.0, x)
    elif op in _BINARY:
        stack[1] = _ieee(lambda: _BINARY[op](y, x), y, x)
        stack[:-1] = stack[1:]
    else:
        raise TokenError(f'invalid in-line math entry "{item}"')


def _items(text: str) -> list[tuple[str, bool, bool]]:
    """The items of an array token: (text, quoted, ends a matrix row)."""
    scan = _Scanner(text, _DELIMS + _ROW_END)
    out: list[tuple[str, bool, bool]] = []
    while True:
        scan.last = " "
        item, quoted = scan.token()
        if item == "":
            return out
        out.append((item, quoted, scan.last == _ROW_END))


def reals(tok: Token) -> tuple[float, ...]:
    """An array of numbers: ``[1 2 3]``, ``(1, 2, 3)``, ``"1 2 3"`` or a bare single value."""
    out: list[float] = []
    for item, quoted, ends_row in _items(tok.text):
        out.append(real(Token("", item, quoted)))
        if ends_row:  # OpenDSS reads a plain array up to the first row end
            break
    return tuple(out)


def strings(tok: Token) -> tuple[str, ...]:
    """An array of words (bus names, connections, object names)."""
    return tuple(item for item, _, _ in _items(tok.text))


def matrix_rows(tok: Token) -> tuple[tuple[float, ...], ...]:
    """The rows of a matrix token, split at ``|`` (a lower triangle or a full matrix)."""
    rows: list[tuple[float, ...]] = []
    row: list[float] = []
    for item, quoted, ends_row in _items(tok.text):
        row.append(real(Token("", item, quoted)))
        if ends_row:
            rows.append(tuple(row))
            row = []
    if row:
        rows.append(tuple(row))
    return tuple(rows)


def symmetric(rows: tuple[tuple[float, ...], ...], order: int) -> tuple[tuple[float, ...], ...]:
    """A square symmetric matrix of the given order from rows, as OpenDSS's ParseAsSymMatrix
    fills it: row i's entry j sets (i, j) and (j, i), later rows overwriting; missing entries 0."""
    m = [[0.0] * order for _ in range(order)]
    for i, row in enumerate(rows[:order]):
        for j, value in enumerate(row[:order]):
            m[i][j] = value
            m[j][i] = value
    return tuple(tuple(r) for r in m)


def yes(text: str) -> bool:
    """OpenDSS's InterpretYesNo: true where the word begins with y or t."""
    return text[:1].lower() in ("y", "t")
