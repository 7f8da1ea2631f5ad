"""Render the case-format reference from the schema: ``python -m mgflow.case.docs``."""

from __future__ import annotations

from mgflow.case import schema
from mgflow.case.schema import GROUP, REQUIRED, ROWS, Key

HEADER = """# mgflow case-format reference

Generated from `mgflow/case/schema.py` by `python -m mgflow.case.docs` (also printed by
`mgflow format`); a test keeps it in step with the schema. Format version 1 is a
contract: keys are added, never changed in meaning; keys marked *(mgflow)* are
additions of mgflow to the original contract.
A key with no default is optional and absent unless given. Unknown keys are errors.
Tables marked CSV may be given as the name of a CSV file (relative to the YAML file)
whose columns are the keys, nested keys flattened with a dot (`feeder.r_ohm`); empty
cells are absent keys; lines starting with `#` are comments.
"""

UNBALANCED_HEADER = """# Unbalanced cases (phase coordinates)

A case holding any key below that the balanced tables lack (a table `linecodes`, `transformers`,
`capacitors`, `reactors` or `regulators`, `base.v_bases_kv`, `buses[].phases`, `lines[].phases`,
`loads[].conn`, a per-phase `p_kw`, ...) is an unbalanced case: it is read by these tables instead,
solved in phase coordinates by `mgflow solve` (the result and report of an OpenDSS script), and
refused by the balanced studies. Every other case reads as above. `mgflow convert FEEDER.dss --to
case.yaml` writes one. Conductors are letters of a bus's phases (a, b, c; n its neutral), as OpenDSS's
nodes 1, 2, 3, 4; a wye element without n has its neutral on the earth. Ids are unique per table.
"""

# Keys of the original contract beside those the docs mark as mgflow's; every other key is an addition.
_CONTRACT_EXTRA = {
    "buses.v_base_kv",
    "buses.gs_kw",
    "buses.bs_kvar",
    "lines.b_pu",
    "lines.tap_ratio",
    "lines.shift_deg",
}


def _default(key: Key) -> str:
    if key.default is REQUIRED:
        return "required"
    if key.default is None or key.kind in (GROUP, ROWS):
        return ""
    if key.default == "":
        return '""'
    if isinstance(key.default, bool):
        return str(key.default).lower()
    return f"{key.default:g}" if isinstance(key.default, float) else str(key.default)


def _type(key: Key) -> str:
    text = key.kind
    if key.choices:
        text = " \\| ".join(key.choices)
    if key.sign != schema.ANY:
        text += f" {key.sign}"
    if key.refers_to:
        text += f" ({key.refers_to} id)"
    return text


def _rows(key: Key, path: str, table: str) -> list[str]:
    lines = []
    for sub in key.keys:
        name = f"{path}{sub.name}"
        extra = " *(mgflow)*" if f"{table}.{name}" in _CONTRACT_EXTRA else ""
        if sub.kind in (GROUP, ROWS) and sub.keys:
            lines.append(f"| `{name}` | {sub.kind} | | {_default(sub)} | {sub.doc}{extra} |")
            lines += _rows(sub, f"{name}[]." if sub.kind == ROWS else f"{name}.", table)
        else:
            lines.append(f"| `{name}` | {_type(sub)} | {sub.unit} | {_default(sub)} | {sub.doc}{extra} |")
    return lines


def _section(key: Key, title: str, path: str, csv_tables: tuple[str, ...] = schema.CSV_TABLES) -> list[str]:
    csv_note = " (CSV)" if key.name in csv_tables else ""
    kind = "list of rows" if key.kind == ROWS else "mapping"
    out = [f"## `{title}`{csv_note}", "", f"{key.doc.capitalize()}; {kind}, {_default(key) or 'optional'}.", ""]
    out += ["| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
    out += _rows(key, path, key.name)
    if key.rules:
        out += ["", *(f"- {rule}" for rule in key.rules)]
    out.append("")
    return out


def reference() -> str:
    out = [HEADER, "## top level", "", "| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
    sections = []
    for key in schema.CASE.keys:
        if key.kind in (GROUP, ROWS):
            out.append(f"| `{key.name}` | {key.kind} | | {_default(key)} | {key.doc} (below) |")
            sections.append(key)
        else:
            out.append(f"| `{key.name}` | {_type(key)} | {key.unit} | {_default(key)} | {key.doc} |")
    out.append("")
    for key in sections:
        out += _section(key, key.name, "")
    out += [UNBALANCED_HEADER, "## unbalanced: top level", ""]
    out += ["| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
    tables = [key for key in schema.UNBALANCED_CASE.keys if key.kind in (GROUP, ROWS)]
    out += [f"| `{key.name}` | {_type(key)} | {key.unit} | {_default(key)} | {key.doc} |" for key in
            schema.UNBALANCED_CASE.keys if key not in tables]  # fmt: skip
    out += [f"| `{key.name}` | {key.kind} | | {_default(key)} | {key.doc} (below) |" for key in tables]
    out.append("")
    for key in tables:
        out += _section(key, f"unbalanced: {key.name}", "", schema.UNBALANCED_CSV_TABLES)
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    print(reference(), end="")
