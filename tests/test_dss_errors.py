"""Bad OpenDSS scripts give the typed error (DssError, a CaseError: exit code 2) naming the file,
the line, the class, the object and the property; OpenDSS refuses the same scripts. And where
comments and white space fall does not change what a script means (hypothesis)."""

from __future__ import annotations

from pathlib import Path

import pytest
from dss_opendss import dss, engine, run_until_solve
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.cli import ERROR_TABLE
from mgflow.dss import DssError, read_dss
from mgflow.errors import CaseError

HEAD = "Clear\nNew Circuit.t basekv=12.47\n"

# (script after HEAD, the line of the fault, class, object, property, a word of the message,
#  why OpenDSS goes on where it does not refuse the script)
BAD = [
    ("New Lion.l1 bus1=a\n", 3, None, None, None, "unknown class", None),
    ("New Line.l1 bus1=a\n~ bus2=b lenght=3\n", 4, "Line", "l1", "lenght", "unknown property", None),
    ("New Line.l1 bus1=a length=3..2\n", 3, "Line", "l1", "Length", "number", None),
    ("New Load.x bus1=a\n~ kW=(1 0 /)\n", 4, "Load", "x", "kW", "math", "it takes 1/0 as infinity"),
    ("New Load.x bus1=a model=two\n", 3, "Load", "x", "Model", "number", None),
    ("New Load.x bus1=a.1.b\n", 3, "Load", "x", "Bus1", "node", "it reads a bad node as node -1"),
    ("New Load.x bus1=a conn=star\n", 3, "Load", "x", "Conn", "connection", "it keeps the connection it had"),
    ("Redirect nowhere.dss\n", 3, None, None, None, "not found", None),
    ("New Line.l1 bus1=a linecode=nocode\n", 3, "Line", "l1", "LineCode", "not defined", None),
    ("Edit Load.ghost kW=3\n", 3, None, None, None, "not defined", "it edits nothing"),
    ("New Line.l1 bus1=a bus2=b\nOpen Line.l1 1\n", 4, None, None, None, "changes the circuit", "it opens the line"),
    ("New Transformer.t windings=2\n~ wdg=3 kv=1\n", 4, "Transformer", "t", "Wdg", "outside", None),
    ("Set nosuchoption=1\n", 3, None, None, "nosuchoption", "unknown option", None),
    ("Frobnicate everything\n", 3, None, None, None, "unknown command", None),
    ("New Load.x bus1=a\nNew Circuit.again\n", 4, None, None, None, "second circuit", None),
    # after Enabled comes Like (the last property): the next value has nowhere to go
    (
        "New Load.x bus1=a\nNew Load.y bus1=b enabled=yes x 5\n",
        4,
        "Load",
        "y",
        None,
        "too many values",
        "it ignores it",
    ),
]
_FIELDS = ("body", "line", "cls", "name", "key", "word", "opendss_goes_on")


@pytest.mark.parametrize(_FIELDS, BAD)
def test_bad_input_names_file_line_class_object_property(tmp_path, body, line, cls, name, key, word, opendss_goes_on):
    script = tmp_path / "bad.dss"
    script.write_text(HEAD + body)
    with pytest.raises(DssError) as caught:
        read_dss(script)
    err = caught.value
    assert isinstance(err, CaseError)
    assert err.file == f"{script}:{line}" and err.line == line
    assert (err.table, err.row, err.key) == (cls, name, key)
    assert word in err.message
    assert str(err).startswith(f"{script}:{line}")


@pytest.mark.parametrize(_FIELDS, BAD)
def test_opendss_refuses_the_same_scripts(tmp_path, body, line, cls, name, key, word, opendss_goes_on):
    script = tmp_path / "bad.dss"
    script.write_text(HEAD + body)
    if opendss_goes_on:
        pytest.skip(f"OpenDSS does not refuse this one: {opendss_goes_on}; the reader does")
    with pytest.raises(dss.DSSException):
        run_until_solve(engine(), script)


def test_an_error_in_a_redirected_file_names_that_file(tmp_path):
    (tmp_path / "codes.dss").write_text("New Linecode.a nphases=1\n\nNew Linecode.b nphases=x\n")
    script = tmp_path / "main.dss"
    script.write_text(HEAD + "Redirect codes.dss\n")
    with pytest.raises(DssError) as caught:
        read_dss(script)
    assert caught.value.file == f"{tmp_path / 'codes.dss'}:3"
    assert (caught.value.table, caught.value.row, caught.value.key) == ("LineCode", "b", "NPhases")


def test_dss_errors_map_to_the_bad_input_exit_code():
    codes = [code for kind, code, _ in ERROR_TABLE if issubclass(DssError, kind)]
    assert codes[0] == 2


def test_missing_script_and_a_script_without_a_circuit(tmp_path):
    with pytest.raises(DssError, match="no such file"):
        read_dss(tmp_path / "absent.dss")
    empty = tmp_path / "empty.dss"
    empty.write_text("! nothing here\nSet voltagebases=[1]\n")
    with pytest.raises(DssError, match="defines no circuit"):
        read_dss(empty)


_COMMANDS = [
    ("New", "Circuit.t", [("basekv", "4.16"), ("pu", "1.02")]),
    ("New", "Linecode.c", [("nphases", "2"), ("rmatrix", "[0.1 | 0.02 0.12]"), ("units", "km")]),
    ("New", "Line.l", [("bus1", "a.1.2"), ("bus2", "b.1.2"), ("linecode", "c"), ("length", "(3 2 /)")]),
    ("New", "Load.x", [("bus1", "b.1"), ("phases", "1"), ("kV", "2.4"), ("kW", "10"), ("kvar", "3")]),
    ("New", "Transformer.t", [("buses", "(b c)"), ("kvs", '"4.16 0.48"'), ("xhl", "2")]),
]
_GAP = st.sampled_from([" ", "  ", "\t", " \t "])
_COMMENT = st.sampled_from(["", " ! note", " // note", "! kW=99", "\t!~ x=1"])


@st.composite
def _rendered(draw) -> str:
    lines: list[str] = []
    for verb, obj, params in _COMMANDS:
        if draw(st.booleans()):
            lines.append(draw(st.sampled_from(["", "! a comment line", "// another", "/* block\nkW=1\n*/"])))
        split = draw(st.integers(0, len(params)))  # params after this go on continuation lines
        head = draw(_GAP).lstrip() + verb + draw(_GAP) + obj
        parts = [draw(_GAP) + name + draw(st.sampled_from(["=", " = ", "= "])) + value for name, value in params]
        lines.append(head + "".join(parts[:split]) + draw(_COMMENT))
        lines.extend(draw(st.sampled_from(["~", "more", "M"])) + p + draw(_COMMENT) for p in parts[split:])
    return "\n".join(lines) + "\n"


def _meaning(text: str, tmp: Path) -> list[tuple]:
    script = tmp / "case.dss"
    script.write_text(text)
    circuit = read_dss(script)
    return [(o.full_name, o.props, o.enabled) for o in circuit.objects]


@settings(max_examples=60, deadline=None)
@given(text=_rendered())
def test_comments_and_white_space_do_not_change_the_circuit(tmp_path_factory, text):
    tmp = tmp_path_factory.mktemp("ws")
    plain = "\n".join(f"{v} {o} " + " ".join(f"{n}={x}" for n, x in p) for v, o, p in _COMMANDS) + "\n"
    assert _meaning(text, tmp) == _meaning(plain, tmp)
