"""The subset of MATLAB that MATPOWER case files are written in, evaluated exactly.

MATPOWER's library ends many cases with statements that change ``mpc`` (ohm -> p.u.,
kW -> MW, Q from a power factor); ignoring them solves other numbers. So the whole file
is evaluated: assignments of matrices, cells, strings and arithmetic expressions,
indexed assignment ``mpc.bus(:, [PD QD]) = ...``, MATPOWER's named column constants
(``[...] = idx_bus;``), ``if``/``else``/``end`` and a handful of functions. Anything else
is refused with its line number: a statement that is not understood is never skipped.
"""

from __future__ import annotations

import io
import math
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mgflow.errors import CaseError

# What MATPOWER's idx_* functions return, in the order of their outputs (idx_bus: PQ PV
# REF NONE BUS_I ... MU_VMIN; idx_gen: GEN_BUS ... PMIN MU_PMAX ... MU_QMIN PC1 ... APF;
# idx_brch: F_BUS ... BR_STATUS PF ... MU_ST ANGMIN ANGMAX MU_ANGMIN MU_ANGMAX).
INDEX_FUNCTIONS: dict[str, tuple[float, ...]] = {
    "idx_bus": (1, 2, 3, 4, *range(1, 18)),
    "idx_gen": (*range(1, 11), 22, 23, 24, 25, *range(11, 22)),
    "idx_brch": (*range(1, 12), *range(14, 20), 12, 13, 20, 21),
    "idx_cost": (1, 2, 1, 2, 3, 4, 5),
}

Matrix = np.ndarray  # always 2-D: MATLAB has no scalars, only 1-by-1 matrices


class _RefusedError(Exception):
    """A construct outside the subset, or an error MATLAB itself would raise."""

    def __init__(self, message: str, line: int) -> None:
        super().__init__(message)
        self.line = line


# ---------------------------------------------------------------------------------------
# Source text: comments, block comments and continuations removed, line numbers kept.


def _code_lines(text: str) -> list[tuple[int, str]]:
    """(line number, code) with %-comments, %{ ... %} blocks and ... continuations gone."""
    lines: list[tuple[int, str]] = []
    depth = 0
    pending = ""
    pending_line = 0
    for number, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if stripped == "%{":
            depth += 1
            continue
        if stripped == "%}" and depth:
            depth -= 1
            continue
        if depth:
            continue
        code = _strip_comment(raw)
        continued = code.rstrip().endswith("...")
        if continued:
            code = code.rstrip()[:-3]
        if not pending:
            pending_line = number
        pending += code + " "
        if not continued:
            lines.append((pending_line, pending))
            pending = ""
    if pending:
        lines.append((pending_line, pending))
    return lines


def _strip_comment(line: str) -> str:
    if "%" not in line:
        return line
    quoted = False
    previous = ""
    for position, char in enumerate(line):
        if char == "'":
            # a quote after a value is MATLAB's transpose, not a string
            if quoted or not (previous.isalnum() or previous in ")]}_.'"):
                quoted = not quoted
        elif char == "%" and not quoted:
            return line[:position]
        if not char.isspace():
            previous = char
    return line


# ---------------------------------------------------------------------------------------
# Tokens


@dataclass(frozen=True)
class _Token:
    kind: str  # num, name, str, op, sep (',' ';' or newline), matrix (pre-read numbers), cells (pre-read texts), end
    text: str
    line: int
    space_before: bool
    value: Any = None


_TOKEN = re.compile(
    r"(?P<space>[ \t\r\f\v]+)"
    r"|(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?)"
    r"|(?P<name>[A-Za-z_]\w*)"
    r"|(?P<op>\.\*|\./|\.\^|\.'|==|~=|<=|>=|&&|\|\||[-+*/\\^()\[\]{}=<>&|~:.,;'@!])"
)
_NUMBERS_ONLY = re.compile(r"[-+0-9.eEInfNa\s,;]*")  # what a plain numeric matrix body can hold


def _tokens(lines: list[tuple[int, str]]) -> list[_Token]:
    out: list[_Token] = []
    at = 0
    while at < len(lines):
        fast = _numeric_matrix(lines, at) or _string_cells(lines, at)
        if fast is not None:
            tokens, at = fast
            out.extend(tokens)
            continue
        number, code = lines[at]
        _tokenize_line(code, number, out)
        out.append(_Token("sep", "\n", number, False))
        at += 1
    out.append(_Token("end", "", lines[-1][0] if lines else 1, False))
    return out


def _tokenize_line(code: str, line: int, out: list[_Token]) -> None:
    position = 0
    space = False
    while position < len(code):
        char = code[position]
        if char == "'" and not _is_transpose(out, line, space):
            end = position + 1
            while True:
                end = code.find("'", end)
                if end < 0:
                    raise _RefusedError("unterminated string", line)
                if end + 1 < len(code) and code[end + 1] == "'":
                    end += 2
                    continue
                break
            out.append(
                _Token("str", code[position : end + 1], line, space, code[position + 1 : end].replace("''", "'"))
            )
            position, space = end + 1, False
            continue
        found = _TOKEN.match(code, position)
        if found is None:
            raise _RefusedError(f"unexpected character {char!r}", line)
        kind = found.lastgroup or "op"
        if kind == "space":
            space = True
        else:
            text = found.group()
            if kind == "op" and text in ",;":
                kind = "sep"
            out.append(_Token(kind, text, line, space))
            space = False
        position = found.end()


def _is_transpose(out: list[_Token], line: int, space: bool) -> bool:
    if not out or out[-1].line != line or space:
        return False
    last = out[-1]
    return last.kind in ("num", "name", "str") or last.text in (")", "]", "}", "'", ".'")


_OPENING = re.compile(r"\s*([A-Za-z_]\w*)(?:\.([A-Za-z_]\w*))?\s*=\s*\[([^\]\['{}]*)$")
_CLOSING = re.compile(r"([^\]\['{}]*)\]\s*;?\s*$")
_BRACKET = re.compile(r"[\]\['{}]")


def _numeric_matrix(lines: list[tuple[int, str]], first: int) -> tuple[list[_Token], int] | None:
    """``name = [numbers];`` read in one pass: nearly all of a large case file is such
    matrices, and a tokenizer that looked at every number would take seconds on 70 000
    buses. Anything else in the brackets (an expression, a string) returns None and is
    tokenized as usual."""
    line, code = lines[first]
    opening = _OPENING.match(code)
    if opening is None:
        return None
    pieces = [(line, opening.group(3))]
    last = first
    closing = _CLOSING.fullmatch(opening.group(3).rstrip()) if "]" in code else None
    if "]" in opening.group(3):
        return None
    while closing is None:
        last += 1
        if last == len(lines):
            return None
        line, code = lines[last]
        closing = _CLOSING.match(code)
        if closing is None:
            if _BRACKET.search(code):
                return None
            pieces.append((line, code))
    pieces.append((line, closing.group(1)))
    if not all(_NUMBERS_ONLY.fullmatch(piece) for _, piece in pieces):
        return None
    value = _matrix_at_once(pieces)
    if value is None:
        value = _matrix_cell_by_cell(pieces, opening.group(2) or opening.group(1))
    if value is None:
        return None
    return _assigned(opening, lines[first][0], line, _Token("matrix", "[...]", lines[first][0], True, value)), last + 1


def _matrix_at_once(pieces: list[tuple[int, str]]) -> Matrix | None:
    """The numbers of a matrix body (rows split by ';' or a line end, cells by ',' or
    spaces) in numpy's one C pass, or None where it cannot take them (a ragged row, a cell
    that is not one number, no rows): ``_matrix_cell_by_cell`` then reads them and says
    what is wrong where. Each cell is parsed as ``float()`` parses it (both call
    ``PyOS_string_to_double`` on the cell's text), so the result is the same to the bit; a
    70k-bus case's 3.4M cells take 0.3 s here against 1.5 s cell by cell."""
    body = "\n".join(piece for _, piece in pieces).replace(";", "\n").replace(",", " ")
    if not body.strip():
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # numpy warns of an empty input: the exact path decides
            value: Matrix = np.loadtxt(io.StringIO(body), dtype=float, ndmin=2, comments=None)
    except (ValueError, UserWarning):
        return None
    return value


def _matrix_cell_by_cell(pieces: list[tuple[int, str]], table: str) -> Matrix | None:
    """The numbers of a matrix body, each cell by ``float()``; None if a cell is not a
    number (the tokenizer then reads the body as expressions), a ragged row refused with its
    line."""
    rows: list[list[float]] = []
    row_lines: list[int] = []
    for piece_line, piece in pieces:
        for fragment in piece.split(";"):
            cells = fragment.replace(",", " ").split()
            if cells:
                try:
                    rows.append([float(cell) for cell in cells])
                except ValueError:
                    return None
                row_lines.append(piece_line)
    widths = {len(row) for row in rows}
    if len(widths) > 1:
        bad = next(k for k, row in enumerate(rows) if len(row) != len(rows[0]))
        raise _RaggedRowError(
            f"row {bad + 1} has {len(rows[bad])} columns, the first row {len(rows[0])}", row_lines[bad], bad + 1, table
        )
    return np.array(rows, dtype=float) if rows else np.zeros((0, 0))


def _assigned(opening: re.Match[str], start: int, end: int, value: _Token) -> list[_Token]:
    """The tokens of ``name = <value>;`` (or ``name.field = ...``), the value pre-read."""
    tokens = [_Token("name", opening.group(1), start, False)]
    if opening.group(2):
        tokens += [_Token("op", ".", start, False), _Token("name", opening.group(2), start, False)]
    return [*tokens, _Token("op", "=", start, True), value, _Token("sep", ";", end, False)]


_CELLS_OPENING = re.compile(r"\s*([A-Za-z_]\w*)(?:\.([A-Za-z_]\w*))?\s*=\s*\{\s*$")
_CELL_LINE = re.compile(r"\s*'((?:[^']|'')*)'\s*;?\s*")
_CELLS_CLOSING = re.compile(r"\s*\}\s*;?\s*")


def _string_cells(lines: list[tuple[int, str]], first: int) -> tuple[list[_Token], int] | None:
    """``name = {`` then one quoted text a line, then ``};``, read in one pass: a large
    case's bus names, generator types and fuels (210k lines of case_ACTIVSg70k) would
    otherwise each go through the tokenizer and the expression parser to make a list of
    texts the power flow never reads. Any other line returns None: tokenized as usual."""
    opening = _CELLS_OPENING.match(lines[first][1])
    if opening is None:
        return None
    texts: list[str] = []
    for last in range(first + 1, len(lines)):
        line, code = lines[last]
        if _CELLS_CLOSING.fullmatch(code):
            cells = _Token("cells", "{...}", lines[first][0], True, texts)
            return _assigned(opening, lines[first][0], line, cells), last + 1
        cell = _CELL_LINE.fullmatch(code)
        if cell is not None:
            texts.append(cell.group(1).replace("''", "'"))
        elif code.strip():
            return None
    return None


# ---------------------------------------------------------------------------------------
# Values


def _matrix(value: Any, line: int) -> Matrix:
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, str):
        return np.array([[float(ord(c)) for c in value]]) if value else np.zeros((0, 0))
    raise _RefusedError(f"expected a number or a matrix, got {_what(value)}", line)


def _scalar(value: Any, line: int) -> float:
    matrix = _matrix(value, line)
    if matrix.size != 1:
        raise _RefusedError(f"expected a single number, got a {matrix.shape[0]}x{matrix.shape[1]} matrix", line)
    return float(matrix.reshape(-1)[0])


def _what(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"a {value.shape[0]}x{value.shape[1]} matrix"
    if isinstance(value, str):
        return "text"
    if isinstance(value, list):
        return "a cell array"
    if isinstance(value, dict):
        return "a struct"
    return type(value).__name__


def _number(x: float) -> Matrix:
    return np.array([[x]], dtype=float)


def _elementwise(op: Callable[[Matrix, Matrix], Matrix], a: Any, b: Any, line: int, name: str) -> Matrix:
    left, right = _matrix(a, line), _matrix(b, line)
    try:
        np.broadcast_shapes(left.shape, right.shape)
    except ValueError:
        raise _RefusedError(
            f"{name}: sizes {left.shape[0]}x{left.shape[1]} and {right.shape[0]}x{right.shape[1]} do not agree", line
        ) from None
    with np.errstate(all="ignore"):
        result = op(left.astype(float), right.astype(float))
    return np.asarray(result)


def _times(a: Any, b: Any, line: int) -> Matrix:
    left, right = _matrix(a, line), _matrix(b, line)
    if left.size == 1 or right.size == 1:
        return _elementwise(np.multiply, left, right, line, "*")
    if left.shape[1] != right.shape[0]:
        raise _RefusedError(f"*: inner sizes {left.shape[1]} and {right.shape[0]} do not agree", line)
    return np.asarray(left.astype(float) @ right.astype(float))


def _divide(a: Any, b: Any, line: int) -> Matrix:
    if _matrix(b, line).size != 1:
        raise _RefusedError("/ by a matrix (a linear solve) is not evaluated; divide by a number or use ./", line)
    return _elementwise(np.divide, a, b, line, "/")


def _power(a: Any, b: Any, line: int) -> Matrix:
    if _matrix(a, line).size != 1 or _matrix(b, line).size != 1:
        raise _RefusedError("^ of a matrix is not evaluated; use .^ for element-wise powers", line)
    return _elementwise(np.power, a, b, line, "^")


def _comparison(fn: Callable[[Matrix, Matrix], Matrix], name: str) -> Callable[[Any, Any, int], Matrix]:
    def apply(a: Any, b: Any, line: int) -> Matrix:
        return _elementwise(lambda x, y: np.asarray(fn(x, y), dtype=bool), a, b, line, name)

    return apply


_BINARY: dict[str, Callable[[Any, Any, int], Matrix]] = {
    "+": lambda a, b, line: _elementwise(np.add, a, b, line, "+"),
    "-": lambda a, b, line: _elementwise(np.subtract, a, b, line, "-"),
    "*": _times,
    "/": _divide,
    "^": _power,
    ".*": lambda a, b, line: _elementwise(np.multiply, a, b, line, ".*"),
    "./": lambda a, b, line: _elementwise(np.divide, a, b, line, "./"),
    ".^": lambda a, b, line: _elementwise(np.power, a, b, line, ".^"),
}
_BINARY.update(
    {
        name: _comparison(fn, name)
        for name, fn in (
            ("==", np.equal),
            ("~=", np.not_equal),
            ("<", np.less),
            ("<=", np.less_equal),
            (">", np.greater),
            (">=", np.greater_equal),
            ("&", np.logical_and),
            ("|", np.logical_or),
            ("&&", np.logical_and),
            ("||", np.logical_or),
        )
    }
)


def _unary(fn: Callable[[Matrix], Matrix]) -> Callable[[list[Any], int], Matrix]:
    def call(args: list[Any], line: int) -> Matrix:
        if len(args) != 1:
            raise _RefusedError(f"takes one argument, got {len(args)}", line)
        with np.errstate(all="ignore"):
            return np.asarray(fn(_matrix(args[0], line).astype(float)))

    return call


def _find(args: list[Any], line: int) -> Matrix:
    if len(args) != 1:
        raise _RefusedError(f"find takes one argument here, got {len(args)}", line)
    matrix = _matrix(args[0], line)
    found: Matrix = np.flatnonzero(matrix.T.reshape(-1) != 0).astype(float) + 1.0  # column-major, 1-based
    return found.reshape(1, -1) if matrix.shape[0] == 1 else found.reshape(-1, 1)


def _size_args(args: list[Any], line: int) -> tuple[int, int]:
    dims = [int(_scalar(a, line)) for a in args]
    if len(dims) == 1:
        return dims[0], dims[0]
    if len(dims) == 2:
        return dims[0], dims[1]
    raise _RefusedError("expected one or two sizes", line)


def _dims(args: list[Any], line: int, which: Callable[[Matrix], float]) -> Matrix:
    if len(args) != 1:
        raise _RefusedError(f"takes one argument here, got {len(args)}", line)
    return _number(which(_matrix(args[0], line)))


def _reduce(fn: Callable[..., Any]) -> Callable[[list[Any], int], Matrix]:
    def call(args: list[Any], line: int) -> Matrix:
        if len(args) != 1:
            raise _RefusedError(f"takes one argument here, got {len(args)}", line)
        matrix = _matrix(args[0], line).astype(float)
        axis = 1 if matrix.shape[0] == 1 else 0  # MATLAB reduces a row vector along the row
        return np.asarray(fn(matrix, axis=axis, keepdims=True))

    return call


FUNCTIONS: dict[str, Callable[[list[Any], int], Matrix]] = {
    "sqrt": _unary(np.sqrt),
    "exp": _unary(np.exp),
    "log": _unary(np.log),
    "log10": _unary(np.log10),
    "abs": _unary(np.abs),
    "sin": _unary(np.sin),
    "cos": _unary(np.cos),
    "tan": _unary(np.tan),
    "asin": _unary(np.arcsin),
    "acos": _unary(np.arccos),
    "atan": _unary(np.arctan),
    "round": _unary(lambda x: np.where(x >= 0, np.floor(x + 0.5), np.ceil(x - 0.5))),
    "floor": _unary(np.floor),
    "ceil": _unary(np.ceil),
    "isinf": _unary(np.isinf),
    "isnan": _unary(np.isnan),
    "find": _find,
    "ones": lambda args, line: np.ones(_size_args(args, line)),
    "zeros": lambda args, line: np.zeros(_size_args(args, line)),
    "size": lambda args, line: (
        np.array([list(_matrix(args[0], line).shape)], dtype=float)
        if len(args) == 1
        else _number(float(_matrix(args[0], line).shape[int(_scalar(args[1], line)) - 1]))
    ),
    "length": lambda args, line: _dims(args, line, lambda m: float(max(m.shape) if m.size else 0)),
    "numel": lambda args, line: _dims(args, line, lambda m: float(m.size)),
    "sum": _reduce(np.sum),
    "max": _reduce(np.max),
    "min": _reduce(np.min),
}
CONSTANTS = {
    "pi": math.pi,
    "Inf": math.inf,
    "inf": math.inf,
    "NaN": math.nan,
    "nan": math.nan,
    "eps": float(np.finfo(float).eps),
    "true": 1.0,
    "false": 0.0,
}


# ---------------------------------------------------------------------------------------
# Evaluation: a recursive-descent parser that computes as it reads.


@dataclass
class Evaluated:
    """What a case file left in its output struct, and the function's name."""

    fields: dict[str, Any]
    function_name: str | None = None


class _Interpreter:
    def __init__(self, tokens: list[_Token]) -> None:
        self.tokens = tokens
        self.at = 0
        self.variables: dict[str, Any] = {}
        self.output = "mpc"
        self.function_name: str | None = None
        self.in_matrix = [False]  # whitespace separates elements inside [ ] and { }
        self.index_size: list[int] = []  # what 'end' means inside an index

    # -- token stream
    def peek(self, offset: int = 0) -> _Token:
        return self.tokens[min(self.at + offset, len(self.tokens) - 1)]

    def take(self) -> _Token:
        token = self.peek()
        self.at += 1
        return token

    def expect(self, text: str) -> _Token:
        token = self.take()
        if token.text != text:
            raise _RefusedError(f"expected {text!r}, found {token.text or 'the end of the file'!r}", token.line)
        return token

    def skip_separators(self) -> None:
        while self.peek().kind == "sep":
            self.at += 1

    # -- statements
    def run(self) -> Evaluated:
        self.skip_separators()
        if self.peek().text == "function":
            self.function_header()
        self.block(top=True)
        struct = self.variables.get(self.output)
        if not isinstance(struct, dict):
            raise _RefusedError(f"the file never assigns its output {self.output!r}", self.peek().line)
        return Evaluated(struct, self.function_name)

    def function_header(self) -> None:
        line = self.take().line
        if self.peek(1).text == "=":
            self.output = self.take().text
            self.take()
        elif self.peek().text == "[":
            raise _RefusedError("a case function returns one struct (function mpc = name)", line)
        name = self.take()
        if name.kind != "name":
            raise _RefusedError("expected the function's name", line)
        self.function_name = name.text
        if self.peek().text == "(":
            raise _RefusedError("a case function takes no arguments", line)

    def block(self, top: bool = False, stop: tuple[str, ...] = ()) -> str:
        """Run statements until one of ``stop`` (returned) or the end of the file."""
        while True:
            self.skip_separators()
            token = self.peek()
            if token.kind == "end":
                if not top:
                    raise _RefusedError("'if' without its 'end'", token.line)
                return ""
            if token.kind == "name" and token.text in stop:
                self.take()
                return token.text
            if token.kind == "name" and token.text == "end" and top:
                self.take()  # closes the function
                continue
            if token.kind == "name" and token.text == "return":
                self.take()
                self.skip_to_end()
                return ""
            self.statement()

    def skip_to_end(self) -> None:
        self.at = len(self.tokens) - 1

    def statement(self) -> None:
        token = self.peek()
        if token.kind == "name" and token.text == "if":
            self.take()
            self.if_statement(token.line)
            return
        if token.kind == "name" and token.text in ("for", "while", "switch", "try", "function", "global"):
            raise _RefusedError(f"'{token.text}' is not evaluated in a case file", token.line)
        if token.text == "[" and self.is_multi_assignment():
            self.multi_assignment()
            return
        if token.kind == "name" and self.assignment_follows():
            self.assignment()
            self.end_of_statement()
            return
        raise _RefusedError(
            "only assignments (x = ..., mpc.field = ..., mpc.field(rows, cols) = ...) and if/else/end are evaluated",
            token.line,
        )

    def end_of_statement(self) -> None:
        token = self.peek()
        if token.kind not in ("sep", "end"):
            raise _RefusedError(f"unexpected {token.text!r} after the statement", token.line)

    def if_statement(self, line: int) -> None:
        taken = False
        condition = self.truth(self.expression(), line)
        while True:
            if condition and not taken:
                ended = self.block(stop=("else", "elseif", "end"))
                taken = True
            else:
                ended = self.skip_block()
            if ended == "end":
                return
            condition = self.truth(self.expression(), line) if ended == "elseif" else True

    def skip_block(self) -> str:
        depth = 0
        while True:
            token = self.take()
            if token.kind == "end":
                raise _RefusedError("'if' without its 'end'", token.line)
            if token.kind != "name" or self.index_size:
                continue
            if token.text in ("if", "for", "while", "switch", "try"):
                depth += 1
            elif token.text == "end" and depth:
                depth -= 1
            elif token.text in ("else", "elseif", "end") and not depth:
                return token.text

    def truth(self, value: Any, line: int) -> bool:
        matrix = _matrix(value, line)
        return bool(matrix.size) and bool(np.all(matrix != 0))

    def assignment_follows(self) -> bool:
        """Is this statement 'target = ...' (and not 'a == b')?"""
        depth = 0
        for offset in range(len(self.tokens) - self.at):
            token = self.peek(offset)
            if token.kind in ("sep", "end") and depth == 0:
                return False
            if token.text in ("(", "[", "{"):
                depth += 1
            elif token.text in (")", "]", "}"):
                depth -= 1
            elif token.text == "=" and depth == 0:
                return True
        return False

    def is_multi_assignment(self) -> bool:
        depth = 0
        for offset in range(len(self.tokens) - self.at):
            token = self.peek(offset)
            if token.text == "[":
                depth += 1
            elif token.text == "]":
                depth -= 1
                if depth == 0:
                    return self.peek(offset + 1).text == "="
            elif token.kind == "end":
                return False
        return False

    def multi_assignment(self) -> None:
        line = self.expect("[").line
        names: list[str] = []
        while self.peek().text != "]":
            token = self.take()
            if token.kind == "name":
                names.append(token.text)
            elif token.text != ",":
                raise _RefusedError(f"expected a list of names, found {token.text!r}", token.line)
        self.expect("]")
        self.expect("=")
        function = self.take()
        outputs = INDEX_FUNCTIONS.get(function.text)
        if outputs is None:
            raise _RefusedError(
                f"[...] = {function.text}: only MATPOWER's {', '.join(INDEX_FUNCTIONS)} are evaluated", line
            )
        if len(names) > len(outputs):
            raise _RefusedError(f"{function.text} has {len(outputs)} outputs, {len(names)} names given", line)
        for name, value in zip(names, outputs, strict=False):
            self.variables[name] = _number(value)
        self.end_of_statement()

    def assignment(self) -> None:
        target = self.take()
        line = target.line
        name = target.text
        field_name: str | None = None
        if self.peek().text == "." and self.peek(1).kind == "name":
            self.take()
            field_name = self.take().text
        index: list[Any] | None = None
        if self.peek().text == "(":
            base = self.lookup(name, field_name, line)
            index = self.arguments(_matrix(base, line).shape)
        self.expect("=")
        try:
            value = self.expression()
        except _RaggedRowError as exc:
            exc.table = exc.table or field_name or name
            raise
        if index is not None:
            value = self.assign_indexed(self.lookup(name, field_name, line), index, value, line)
        if field_name is None:
            self.variables[name] = value
            return
        struct = self.variables.setdefault(name, {})
        if not isinstance(struct, dict):
            raise _RefusedError(f"{name} is {_what(struct)}, not a struct", line)
        struct[field_name] = value

    def lookup(self, name: str, field_name: str | None, line: int) -> Any:
        if name not in self.variables:
            raise _RefusedError(f"undefined name {name!r}", line)
        value = self.variables[name]
        if field_name is None:
            return value
        if not isinstance(value, dict) or field_name not in value:
            raise _RefusedError(f"{name}.{field_name} is not defined", line)
        return value[field_name]

    def assign_indexed(self, base: Any, index: list[Any], value: Any, line: int) -> Matrix:
        matrix = _matrix(base, line).astype(float, copy=True)
        rows, cols = self.positions(matrix.shape, index, line)
        source = _matrix(value, line).astype(float)
        count = (len(rows), len(cols))
        if source.size == 1:
            matrix[np.ix_(rows, cols)] = source.reshape(-1)[0]
        elif source.size == count[0] * count[1] and (source.shape == count or 1 in count):
            matrix[np.ix_(rows, cols)] = source.reshape(count, order="F")
        else:
            raise _RefusedError(
                f"cannot assign a {source.shape[0]}x{source.shape[1]} matrix to {count[0]}x{count[1]} places", line
            )
        return matrix

    def positions(self, shape: tuple[int, ...], index: list[Any], line: int) -> tuple[np.ndarray, np.ndarray]:
        if len(index) == 2:
            return self.axis(index[0], shape[0], line), self.axis(index[1], shape[1], line)
        if len(index) == 1 and 1 in shape:
            along = self.axis(index[0], max(shape), line)
            zero = np.zeros(1, dtype=int)
            return (zero, along) if shape[0] == 1 else (along, zero)
        raise _RefusedError("index a matrix with (rows, columns), or a vector with one index", line)

    def axis(self, selector: Any, size: int, line: int) -> np.ndarray:
        if isinstance(selector, str) and selector == ":":
            return np.arange(size)
        matrix = _matrix(selector, line).reshape(-1)
        if matrix.dtype == bool:
            if matrix.size > size:
                raise _RefusedError(f"a logical index of {matrix.size} for {size} elements", line)
            return np.flatnonzero(matrix)
        if matrix.size and (not np.all(np.isfinite(matrix)) or np.any(matrix != np.round(matrix))):
            raise _RefusedError("indices must be whole numbers", line)
        positions: np.ndarray = matrix.astype(int) - 1
        if positions.size and (positions.min() < 0 or positions.max() >= size):
            raise _RefusedError(
                f"index {int(matrix.max() if positions.max() >= size else matrix.min())} is outside 1..{size}", line
            )
        return positions

    def index(self, base: Any, arguments: list[Any], line: int) -> Matrix:
        matrix = _matrix(base, line)
        rows, cols = self.positions(matrix.shape, arguments, line)
        return np.asarray(matrix[np.ix_(rows, cols)])

    def arguments(self, shape: tuple[int, ...]) -> list[Any]:
        self.expect("(")
        self.in_matrix.append(False)
        values: list[Any] = []
        try:
            if self.peek().text == ")":
                self.take()
                return values
            while True:
                position = len(values)
                size = shape[position] if position < len(shape) else 1
                self.index_size.append(size if len(shape) > 1 else max(shape or (1,)))
                try:
                    if self.peek().text == ":" and self.peek(1).text in (",", ")"):
                        self.take()
                        values.append(":")
                    else:
                        values.append(self.expression())
                finally:
                    self.index_size.pop()
                token = self.take()
                if token.text == ")":
                    return values
                if token.text != ",":
                    raise _RefusedError(f"expected ',' or ')', found {token.text!r}", token.line)
        finally:
            self.in_matrix.pop()

    # -- expressions, lowest precedence first
    def expression(self) -> Any:
        return self.binary(0)

    _LEVELS: tuple[tuple[str, ...], ...] = (
        ("||",),
        ("&&",),
        ("|",),
        ("&",),
        ("==", "~=", "<", "<=", ">", ">="),
    )

    def binary(self, level: int) -> Any:
        if level == len(self._LEVELS):
            return self.range()
        left = self.binary(level + 1)
        while self.peek().text in self._LEVELS[level]:
            token = self.take()
            right = self.binary(level + 1)
            left = _BINARY[token.text](left, right, token.line)
        return left

    def range(self) -> Any:
        start = self.additive()
        if self.peek().text != ":":
            return start
        line = self.take().line
        parts = [start, self.additive()]
        if self.peek().text == ":":
            self.take()
            parts.append(self.additive())
        low = _scalar(parts[0], line)
        step = _scalar(parts[1], line) if len(parts) == 3 else 1.0
        high = _scalar(parts[-1], line)
        if step == 0 or not all(math.isfinite(v) for v in (low, step, high)):
            raise _RefusedError("a range needs finite ends and a non-zero step", line)
        count = math.floor((high - low) / step + 1e-10) + 1
        if count > 10_000_000:
            raise _RefusedError(f"a range of {count} elements", line)
        return (low + step * np.arange(max(count, 0), dtype=float)).reshape(1, -1)

    def element_ends(self) -> bool:
        """Inside [ ], 'a -b' is two elements and 'a - b' one, as MATLAB reads them."""
        token, after = self.peek(), self.peek(1)
        return self.in_matrix[-1] and token.space_before and not after.space_before

    def additive(self) -> Any:
        left = self.multiplicative()
        while self.peek().text in ("+", "-") and not self.element_ends():
            token = self.take()
            left = _BINARY[token.text](left, self.multiplicative(), token.line)
        return left

    def multiplicative(self) -> Any:
        left = self.unary()
        while self.peek().text in ("*", "/", ".*", "./"):
            token = self.take()
            left = _BINARY[token.text](left, self.unary(), token.line)
        return left

    def unary(self) -> Any:
        token = self.peek()
        if token.text in ("-", "+", "~", "!"):
            self.take()
            value = _matrix(self.unary(), token.line)
            if token.text == "-":
                return -value.astype(float)
            if token.text == "+":
                return value
            return value == 0
        return self.power()

    def power(self) -> Any:
        base = self.postfix()
        while self.peek().text in ("^", ".^"):
            token = self.take()
            sign = 1.0
            while self.peek().text in ("-", "+"):
                sign *= -1.0 if self.take().text == "-" else 1.0
            exponent = self.postfix()
            if sign < 0:
                exponent = -_matrix(exponent, token.line)
            base = _BINARY[token.text](base, exponent, token.line)
        return base

    def postfix(self) -> Any:
        value = self.primary()
        while True:
            token = self.peek()
            if token.text in ("'", ".'") and not token.space_before:
                self.take()
                value = _matrix(value, token.line).T
            else:
                return value

    def primary(self) -> Any:
        token = self.take()
        if token.kind in ("matrix", "cells"):
            return token.value
        if token.kind == "num":
            return _number(float(token.text.replace("d", "e").replace("D", "e")))
        if token.kind == "str":
            return token.value
        if token.text == "(":
            self.in_matrix.append(False)
            try:
                value = self.expression()
            finally:
                self.in_matrix.pop()
            self.expect(")")
            return value
        if token.text == "[":
            return self.matrix_literal(token.line)
        if token.text == "{":
            return self.cell_literal(token.line)
        if token.kind == "name":
            return self.name(token)
        raise _RefusedError(f"unexpected {token.text or 'end of the file'!r}", token.line)

    def name(self, token: _Token) -> Any:
        text, line = token.text, token.line
        if text == "end" and self.index_size:
            return _number(float(self.index_size[-1]))
        if text in self.variables:
            value = self.variables[text]
            while self.peek().text == "." and self.peek(1).kind == "name" and not self.peek().space_before:
                self.take()
                field_token = self.take()
                if not isinstance(value, dict) or field_token.text not in value:
                    raise _RefusedError(f"{text}.{field_token.text} is not defined", line)
                text = f"{text}.{field_token.text}"
                value = value[field_token.text]
            if self.peek().text == "(" and not (self.in_matrix[-1] and self.peek().space_before):
                if isinstance(value, list):
                    raise _RefusedError(f"{text} is a cell array; its entries do not enter the power flow", line)
                shape = _matrix(value, line).shape
                return self.index(value, self.arguments(shape), line)
            return value
        if text in FUNCTIONS:
            arguments = self.arguments(()) if self.peek().text == "(" else []
            try:
                return FUNCTIONS[text](arguments, line)
            except _RefusedError as exc:
                raise _RefusedError(f"{text}: {exc}", exc.line) from None
        if text in CONSTANTS:
            if self.peek().text == "(" and not (self.in_matrix[-1] and self.peek().space_before):
                return np.full(_size_args(self.arguments(()), line), CONSTANTS[text])
            return _number(CONSTANTS[text])
        raise _RefusedError(f"undefined name {text!r}", line)

    def matrix_literal(self, line: int) -> Any:
        rows = self.rows("]")
        if any(isinstance(item, (list, dict)) for row in rows for item in row):
            raise _RefusedError("a matrix of cells or structs is not evaluated", line)
        if len(rows) == 1 and all(isinstance(item, str) for item in rows[0]):
            return "".join(rows[0])
        blocks = []
        for row in rows:
            parts = [_matrix(item, line) for item in row]
            parts = [p for p in parts if p.size]
            if not parts:
                continue
            if len({p.shape[0] for p in parts}) > 1:
                raise _RefusedError("the elements of a matrix row have different heights", line)
            blocks.append(np.hstack([p.astype(float) for p in parts]))
        if not blocks:
            return np.zeros((0, 0))
        widths = {b.shape[1] for b in blocks}
        if len(widths) > 1:
            counts = [b.shape[1] for b in blocks]
            bad = next(k for k, c in enumerate(counts) if c != counts[0])
            raise _RaggedRowError(f"row {bad + 1} has {counts[bad]} columns, the first row {counts[0]}", line, bad + 1)
        return np.vstack(blocks)

    def cell_literal(self, line: int) -> list[Any]:
        return [item for row in self.rows("}") for item in row]

    def rows(self, closing: str) -> list[list[Any]]:
        self.in_matrix.append(True)
        rows: list[list[Any]] = [[]]
        try:
            while True:
                token = self.peek()
                if token.text == closing:
                    self.take()
                    return [row for row in rows if row]
                if token.kind == "end":
                    raise _RefusedError(f"matrix not closed with {closing!r}", token.line)
                if token.kind == "sep":
                    self.take()
                    if token.text in (";", "\n"):
                        rows.append([])
                    continue
                rows[-1].append(self.expression())
        finally:
            self.in_matrix.pop()


class _RaggedRowError(_RefusedError):
    def __init__(self, message: str, line: int, row: int, table: str | None = None) -> None:
        super().__init__(message, line)
        self.row = row
        self.table = table  # the field assigned, once known


def evaluate(text: str, source: str) -> Evaluated:
    """Run a MATPOWER case file; raise a CaseError naming the line of what is refused."""
    try:
        return _Interpreter(_tokens(_code_lines(text))).run()
    except _RaggedRowError as exc:
        raise CaseError(f"line {exc.line}: {exc}", source, exc.table, str(exc.row)) from None
    except _RefusedError as exc:
        raise CaseError(f"line {exc.line}: {exc}", source) from None
    except RecursionError:
        raise CaseError("expressions nested too deeply to evaluate", source) from None
