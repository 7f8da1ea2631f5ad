"""The C of a step that carries k directions, written with the directions as the lanes of
one vector (GCC's vector extension): each operation of the directional derivative is one
vector operation on all k directions, where CasADi's own C repeats the whole derivative
once a direction, scalar by scalar.

The body is written from the one-direction function's instructions: those that do not
depend on the direction (the step itself and the partial derivatives) stay scalar, once;
those that do become vector operations, the scalar operands broadcast. Each lane then does
the same IEEE operations in the same order as the one-direction function on its direction
(no contraction into fused multiply-adds: ``compiled.FLAGS`` has -ffp-contract=off), so a
product Phi V is the same to the bit as CasADi's k-direction code, which differentiates
each direction alike. The function is compiled for the widest vectors of the machine
(AVX-512, else AVX2, else the baseline's SSE2): on pss_9dg's step, 8 directions take 7 us
against 64 us of CasADi's C (SSE2: 26 us)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

# Operations by CasADi's code: C of their operands (lane or scalar alike for the first ones).
_ARITHMETIC = {
    ca.OP_ADD: "({0}+{1})",
    ca.OP_SUB: "({0}-{1})",
    ca.OP_MUL: "({0}*{1})",
    ca.OP_DIV: "({0}/{1})",
    ca.OP_NEG: "(-{0})",
    ca.OP_TWICE: "(2.*{0})",
    ca.OP_ASSIGN: "{0}",
}
_SCALAR = {
    ca.OP_SQ: "({0}*{0})",
    ca.OP_INV: "(1./{0})",
    ca.OP_SQRT: "sqrt({0})",
    ca.OP_SIN: "sin({0})",
    ca.OP_COS: "cos({0})",
    ca.OP_TAN: "tan({0})",
    ca.OP_EXP: "exp({0})",
    ca.OP_LOG: "log({0})",
    ca.OP_FABS: "fabs({0})",
    ca.OP_FMIN: "fmin({0},{1})",
    ca.OP_FMAX: "fmax({0},{1})",
    ca.OP_ATAN2: "atan2({0},{1})",
    ca.OP_LT: "({0}<{1})",
    ca.OP_LE: "({0}<={1})",
    ca.OP_EQ: "({0}=={1})",
    ca.OP_NE: "({0}!={1})",
    ca.OP_IF_ELSE_ZERO: "({0}?{1}:0)",
    ca.OP_NOT: "(!{0})",
    ca.OP_AND: "({0}&&{1})",
    ca.OP_OR: "({0}||{1})",
}
# a derivative through a branch: the condition is the step's, the value a direction's
_LANE_IF_ELSE_ZERO = "({0}?{1}:(mg_lanes){{0}})"


@dataclass(frozen=True)
class Seeds:
    """Which entries of a one-direction function carry the direction: per input, the first
    column that does (None: none); in the k-direction function lane d of an entry at column
    c is at column c + d. Likewise the output's."""

    input_columns: tuple[int | None, ...]
    output_columns: tuple[int | None, ...]


class NotLanedError(Exception):
    """The function has an operation the lanes are not written for: CasADi's C is kept."""


def lane_body(one: ca.Function, many: ca.Function, seeds: Seeds) -> str:
    """The C body (the braces' inside) of ``many``, the k-direction function of ``one``,
    with the directions as lanes. Raises NotLanedError for an operation outside the tables."""
    k = _lanes(one, many, seeds)
    lane: set[int] = set()  # the work slots that hold a direction now (CasADi reuses slots)
    declared: set[str] = set()
    source: list[str] = []
    for index in range(one.n_instructions()):
        op, inputs, outputs = one.instruction_id(index), one.instruction_input(index), one.instruction_output(index)
        if op == ca.OP_OUTPUT:
            source.append(_store(one, many, seeds, outputs, inputs[0] in lane, _name(inputs[0], inputs[0] in lane), k))
            continue
        target = outputs[0]
        if op == ca.OP_INPUT:
            is_lane, text = _load(one, many, seeds, inputs, k)
        elif op == ca.OP_CONST:
            is_lane, text = False, _constant(one.instruction_constant(index))
        else:
            is_lane, text = _operation(op, [(i, i in lane) for i in inputs])
        (lane.add if is_lane else lane.discard)(target)
        name = _name(target, is_lane)
        declared.add(name)
        source.append(f"  {name}={text};")
    scalars = sorted(n for n in declared if n.startswith("a"))
    vectors = sorted(n for n in declared if n.startswith("v"))
    out = [f"  typedef casadi_real mg_lanes __attribute__((vector_size({8 * k})));"]
    out += [f"  casadi_real {', '.join(scalars[i : i + 12])};" for i in range(0, len(scalars), 12)]
    out += [f"  mg_lanes {', '.join(vectors[i : i + 12])};" for i in range(0, len(vectors), 12)]
    return "\n".join([*out, *source, "  return 0;"])


def replaced(code: str, name: str, body: str) -> str:
    """``code`` (CasADi's C) with the body of ``name``'s static function replaced by
    ``body``, compiled for the machine's widest vectors; unchanged where it has no ``name``."""
    head = re.compile(r"/\* " + re.escape(name) + r":\([^\n]*\*/\nstatic int (casadi_f[0-9]+)\(([^\n]*)\) \{\n")
    match = head.search(code)
    if match is None:
        return code
    end = code.index("\n}\n", match.end())
    signature = f"{_target()}static int {match.group(1)}({match.group(2)}) {{\n"
    return code[: match.start()] + f"/* {name}: lanes */\n" + signature + body + code[end:]


def _target() -> str:
    """The attribute that compiles for this machine's widest vectors (its own library: the
    cache is the machine's, and the attribute is in the code its name hashes)."""
    try:
        flags = set(Path("/proc/cpuinfo").read_text().split())
    except OSError:
        return ""
    for target in ("avx512f", "avx2"):
        if target in flags:
            return f'__attribute__((target("{target}"))) '
    return ""


def _lanes(one: ca.Function, many: ca.Function, seeds: Seeds) -> int:
    for i, column in enumerate(seeds.input_columns):
        if column is not None:
            return int(many.size2_in(i) - one.size2_in(i) + 1)
    raise NotLanedError("no input carries the direction")


def _operation(op: int, operands: list[tuple[int, bool]]) -> tuple[bool, str]:
    """Whether the result is a lane, and its C."""
    names = [_name(slot, is_lane) for slot, is_lane in operands]
    lanes = [is_lane for _, is_lane in operands]
    if not any(lanes):
        form = _ARITHMETIC.get(op) or _SCALAR.get(op)
    elif op == ca.OP_IF_ELSE_ZERO and lanes == [False, True]:
        form = _LANE_IF_ELSE_ZERO
    else:
        form = _ARITHMETIC.get(op)
    if form is None:
        raise NotLanedError(f"CasADi's operation {op} (casadi.OP_*) {'on a direction' if any(lanes) else ''}")
    return any(lanes), form.format(*names)


def _name(slot: int, is_lane: bool) -> str:
    return f"{'v' if is_lane else 'a'}{slot:04d}"


def _constant(value: float) -> str:
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return value.hex()


def _entry(one: ca.Function, index: int, nz: int, output: bool) -> tuple[int, int]:
    sparsity = one.sparsity_out(index) if output else one.sparsity_in(index)
    return int(sparsity.row()[nz]), int(sparsity.get_col()[nz])


def _load(one: ca.Function, many: ca.Function, seeds: Seeds, inputs: list[int], k: int) -> tuple[bool, str]:
    index, nz = inputs
    row, column = _entry(one, index, nz, output=False)
    first = seeds.input_columns[index]
    if first is None or column < first:
        where = many.sparsity_in(index).get_nz(row, column)
        return False, f"arg[{index}] ? arg[{index}][{where}] : 0"
    wheres = [many.sparsity_in(index).get_nz(row, column + d) for d in range(k)]
    return True, f"arg[{index}] ? (mg_lanes){{{', '.join(f'arg[{index}][{w}]' for w in wheres)}}} : (mg_lanes){{0}}"


def _store(
    one: ca.Function, many: ca.Function, seeds: Seeds, outputs: list[int], is_lane: bool, name: str, k: int
) -> str:
    index, nz = outputs
    row, column = _entry(one, index, nz, output=True)
    first = seeds.output_columns[index]
    if first is None or column < first:
        if is_lane:
            raise NotLanedError("a direction reaches an output entry that has none")
        return f"  if (res[{index}]!=0) res[{index}][{many.sparsity_out(index).get_nz(row, column)}]={name};"
    wheres = [many.sparsity_out(index).get_nz(row, column + d) for d in range(k)]
    value = name if is_lane else f"(mg_lanes){{{', '.join([name] * k)}}}"
    stores = " ".join(f"res[{index}][{w}]=({value})[{d}];" for d, w in enumerate(wheres))
    return f"  if (res[{index}]!=0) {{ {stores} }}"
