"""Each syntax rule of OpenDSS scripts, read by mgflow and run by OpenDSS (dss-python) from the
same small script: the values both hold must agree, and where a rule has a closed form (in-line
RPN math, comments dropping text) the value is also checked against it."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from dss_opendss import engine, run_until_solve
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mgflow.dss import BusSpec, DssCircuit, read_dss
from mgflow.dss.classes import CLASSES


def both(tmp_path: Path, text: str, name: str = "case.dss"):
    script = tmp_path / name
    script.write_text(text)
    DSS = engine()
    run_until_solve(DSS, script)
    return read_dss(script), DSS


def theirs(DSS, full_name: str, prop: str) -> str:
    cls, _, name = full_name.partition(".")
    DSS.ActiveCircuit.SetActiveClass(cls)
    DSS.ActiveClass.Name = name
    return DSS.ActiveCircuit.ActiveDSSElement.Properties(prop).Val


def number(DSS, full_name: str, prop: str) -> float:
    return float(theirs(DSS, full_name, prop))


def numbers(DSS, full_name: str, prop: str) -> list[float]:
    text = theirs(DSS, full_name, prop)
    return [float(x) for x in text.replace("[", " ").replace("]", " ").replace(",", " ").replace("|", " ").split()]


def enabled(DSS, full_name: str) -> bool:
    DSS.ActiveCircuit.SetActiveElement(full_name)
    return bool(DSS.ActiveCircuit.ActiveCktElement.Enabled)


def names(circuit: DssCircuit, cls: str) -> set[str]:
    return {o.name.lower() for o in circuit.of_class(cls)}


HEAD = "Clear\nNew Circuit.t basekv=12.47 phases=3\n"


def test_inline_rpn_math_equals_opendss_and_its_closed_form(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "New Line.l bus1=a bus2=b length=(8 1000 /) r1=(2 sqrt) x1=(3 4 ^) c1=(30 sin 1 +) "
        "r0=(1 2 swap -) x0=(2 inv pi *) c0=(100 log10 1 exp ln +) rg=(45 tan)\n",
    )
    line = circuit.get("Line", "l")
    expected = {"Length": 0.008, "R1": math.sqrt(2), "X1": 81.0, "R0": 1.0, "X0": math.pi / 2, "C0": 3.0}
    for prop, value in expected.items():
        assert line.props[prop] == pytest.approx(value, rel=1e-15)
    # OpenDSS's degree uses pi rounded to 12 digits
    assert line.props["C1"] == pytest.approx(1.5, rel=1e-10)
    assert line.props["Rg"] == pytest.approx(1.0, rel=1e-10)
    for prop in [*expected, "C1", "Rg"]:
        assert line.props[prop] == pytest.approx(number(DSS, "Line.l", prop), rel=1e-14)


def test_continuation_lines_edit_the_object_being_defined(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "New Load.a bus1=x phases=1\n\n! a comment between\n~ kV=0.23\nmore kW=4\nM kvar=1.5\n"
        "New Load.b bus1=y\n~ kW=2 kvar=1\n",
    )
    for name, props in {"a": ("kV", "kW", "kvar"), "b": ("kW", "kvar")}.items():
        load = circuit.get("Load", name)
        for prop in props:
            assert load.props[prop] == number(DSS, f"Load.{name}", prop)
    assert circuit.get("Load", "a").props["kW"] == 4.0


def test_like_copies_the_other_object_then_edits(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "New Transformer.a phases=1 windings=2 buses=[p.1 s.1] kvs=[7.2 0.24] kvas=[50 50] %rs=[1 2] xhl=3\n"
        "New Transformer.b like=a buses=[p.2 s.2] kvs=[7.2 0.12]\n"
        "New Load.l1 bus1=s.1 kV=0.24 kW=3 pf=0.9 model=2\nNew Load.l2 like=l1 bus1=s.2 kW=5\n",
    )
    b = circuit.get("Transformer", "b")
    assert b.props["kV"] == (7.2, 0.12) and b.props["kVA"] == (50.0, 50.0) and b.props["%R"] == (1.0, 2.0)
    assert numbers(DSS, "Transformer.b", "kVs") == [7.2, 0.12]
    assert numbers(DSS, "Transformer.b", "kVAs") == [50.0, 50.0]
    assert numbers(DSS, "Transformer.b", "%Rs") == [1.0, 2.0]
    assert b.props["XHL"] == number(DSS, "Transformer.b", "XHL") == 3.0
    l2 = circuit.get("Load", "l2")
    for prop in ("kV", "kW", "PF", "Model"):
        assert l2.props[prop] == number(DSS, "Load.l2", prop)
    DSS.ActiveCircuit.SetActiveElement("Load.l2")
    assert [str(l2.props["Bus1"])] == list(DSS.ActiveCircuit.ActiveCktElement.BusNames)


def test_positional_values_follow_the_class_property_order(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "~ mvasc3=20000 21000\nNew Linecode.c 1 units=km\nNew Line.l a.1 b.1 c 2.5\n"
        "New EnergyMeter.m Line.l 1\nNew Load.x 1 b.1 0.23 7\n",
    )
    line = circuit.get("Line", "l")
    assert line.props["Bus1"] == BusSpec("a", (1,)) and line.props["LineCode"] == "c"
    assert line.props["Length"] == number(DSS, "Line.l", "Length") == 2.5
    assert line.props["Phases"] == number(DSS, "Line.l", "Phases") == 1  # from the line code
    meter = circuit.get("EnergyMeter", "m")
    assert meter.props["Element"].lower() == theirs(DSS, "EnergyMeter.m", "Element").lower()
    assert meter.props["Terminal"] == number(DSS, "EnergyMeter.m", "Terminal") == 1
    assert circuit.find(meter.props["Element"]) is line  # class.name, any case
    source = circuit.vsource
    assert source.props["MVASC1"] == number(DSS, "Vsource.source", "MVASC1") == 21000.0
    load = circuit.get("Load", "x")
    for prop, value in {"Phases": 1, "kV": 0.23, "kW": 7.0}.items():
        assert load.props[prop] == number(DSS, "Load.x", prop) == value


def test_abbreviated_commands_and_properties_resolve_as_opendss_resolves_them(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "New Linecode.c nph=1 r1=0.1 x1=0.2 un=ft\n"
        "New Line.l bus1=a.1 bus2=b.1 lin=c len=30 uni=ft\n"
        "New Line.s bus1=b bus2=c sw=y\n"
        "New Transformer.t ph=1 wi=2 buses=[b.1 d.1] kvs=[7.2 0.24] kvas=[25 25] ppm=0 %load=0.4\n"
        "New Capacitor.k bus1=c kvar=300 kv=12.47 con=d\n"
        "Set voltageb=[12.47 0.416]\ncalcv\n",
    )
    assert circuit.get("LineCode", "c").props["Units"] == theirs(DSS, "LineCode.c", "Units") == "ft"
    line = circuit.get("Line", "l")
    assert line.props["LineCode"] == "c" and line.props["Length"] == number(DSS, "Line.l", "Length") == 30
    assert line.props["Units"] == theirs(DSS, "Line.l", "Units") == "ft"
    assert circuit.get("Line", "s").props["Switch"] is True
    assert theirs(DSS, "Line.s", "Switch").lower() in ("yes", "true")
    t = circuit.get("Transformer", "t")
    assert t.props["ppm_Antifloat"] == number(DSS, "Transformer.t", "ppm_antifloat") == 0.0
    assert list(t.props["%R"]) == numbers(DSS, "Transformer.t", "%Rs") == [0.2, 0.2]
    assert circuit.get("Capacitor", "k").props["Conn"] == theirs(DSS, "Capacitor.k", "Conn").lower() == "delta"
    assert list(circuit.voltage_bases_kv) == list(DSS.ActiveCircuit.Settings.VoltageBases)
    assert circuit.calc_voltage_bases


def test_comments_and_block_comments_drop_their_text(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "New Load.a bus1=x kW=1 ! kW=2\nNew Load.b bus1=y kW=3 // kW=4\n! New Load.c bus1=z\n"
        "// New Load.d bus1=z\n/* a block\nNew Load.e bus1=z\n*/\n/* one line */ \nNew Load.f bus1=z kW=5!x\n",
    )
    assert names(circuit, "Load") == {"a", "b", "f"}
    DSS.ActiveCircuit.SetActiveClass("Load")
    assert {n.lower() for n in DSS.ActiveClass.AllNames} == {"a", "b", "f"}
    for name, kw in {"a": 1.0, "b": 3.0, "f": 5.0}.items():
        assert circuit.get("Load", name).props["kW"] == number(DSS, f"Load.{name}", "kW") == kw


def test_batchedit_edits_the_objects_its_pattern_matches(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "New Load.res_1 bus1=a kW=1\nNew Load.res_2 bus1=b kW=1\nNew Load.shop bus1=c kW=1\n"
        "batchedit load.res_.* kW=7 model=2\n",
    )
    for name in ("res_1", "res_2", "shop"):
        load = circuit.get("Load", name)
        assert load.value("kW") == number(DSS, f"Load.{name}", "kW")
        assert load.value("Model") == number(DSS, f"Load.{name}", "Model")
    assert circuit.get("Load", "shop").value("kW") == 1.0 and circuit.get("Load", "res_2").value("kW") == 7.0


def test_disable_and_enabled_match_opendss(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "New Load.a bus1=x\nNew Load.b bus1=y enabled=no\nNew Load.c bus1=z\nNew Line.l bus1=x bus2=y\n"
        "Disable Load.a\nDisable Line.*\nEnable Load.b\n",
    )
    for obj in circuit.objects:
        if obj.cls in ("Load", "Line"):
            assert obj.enabled == enabled(DSS, obj.full_name), obj.full_name
    assert [o.enabled for o in circuit.of_class("Load")] == [False, True, True]


@pytest.mark.parametrize("quotes", ["[]", "()", '""', "''", "{}"])
def test_arrays_in_every_quote_form(tmp_path, quotes):
    a, b = quotes
    circuit, DSS = both(
        tmp_path,
        HEAD + f"New Transformer.t windings=3 kvs={a}115, 12.47 4.16{b} conns={a}delta wye wye{b}\n"
        f"New Linecode.m nphases=2 rmatrix={a}1 | 0.5 2{b} xmatrix={a}3 0.25 | 0.25 4{b}\n",
    )
    t = circuit.get("Transformer", "t")
    assert list(t.props["kV"]) == numbers(DSS, "Transformer.t", "kVs") == [115.0, 12.47, 4.16]
    assert t.props["Conn"] == ("delta", "wye", "wye")
    m = circuit.get("LineCode", "m")
    assert m.props["RMatrix"] == ((1.0, 0.5), (0.5, 2.0))
    assert m.props["XMatrix"] == ((3.0, 0.25), (0.25, 4.0))
    assert [m.props["RMatrix"][i][j] for i in range(2) for j in range(i + 1)] == numbers(DSS, "LineCode.m", "RMatrix")


def test_frequency_earth_model_and_voltage_bases(tmp_path):
    circuit, DSS = both(
        tmp_path,
        "Clear\nSet DefaultBaseFrequency=50\nNew object=circuit.t basekv=0.4\nSet EarthModel=Carson\n"
        "Edit Vsource.source pu=1.02\nNew Linecode.c nphases=1 r1=0.2 units=km\nSet voltagebases=(0.4)\n",
    )
    assert circuit.base_frequency_hz == DSS.ActiveCircuit.Solution.Frequency == 50.0
    assert circuit.get("LineCode", "c").props["BaseFreq"] == number(DSS, "LineCode.c", "BaseFreq") == 50.0
    DSS.Text.Command = "get earthmodel"
    assert circuit.earth_model == DSS.Text.Result.lower() == "carson"
    assert circuit.vsource.props["pu"] == number(DSS, "Vsource.source", "pu") == 1.02
    assert circuit.name == "t" and list(circuit.voltage_bases_kv) == [0.4]


def test_bus_node_lists(tmp_path):
    circuit, DSS = both(
        tmp_path,
        HEAD + "New Load.d bus1=671.1.2.3 conn=delta\nNew Load.s bus1=692.3.1 phases=1\n"
        "New Capacitor.k bus1=675 phases=1\nNew Line.l bus1=a.3.2 bus2=b.1.0 phases=2\n",
    )
    for obj in circuit.objects:
        if obj.cls in ("Load", "Capacitor", "Line"):
            DSS.ActiveCircuit.SetActiveElement(obj.full_name)
            mine = [str(obj.props[p]) for p in ("Bus1", "Bus2") if p in obj.props]
            assert mine == list(DSS.ActiveCircuit.ActiveCktElement.BusNames), obj.full_name
    assert circuit.get("Load", "s").props["Bus1"] == BusSpec("692", (3, 1))


def test_redirect_and_compile_find_files_relative_with_backslashes_and_any_case(tmp_path):
    (tmp_path / "Sub").mkdir()
    (tmp_path / "Sub" / "Codes.DSS").write_text("New Linecode.c nphases=1 r1=0.3\nRedirect ..\\More.dss\n")
    (tmp_path / "More.dss").write_text("New Linecode.d nphases=1 r1=0.4\n")
    script = tmp_path / "main.dss"
    script.write_text(HEAD + "Redirect sub\\codes.dss\nCompile More\n")  # case and extension as Windows finds them
    circuit = read_dss(script)
    assert names(circuit, "LineCode") == {"c", "d"}
    assert circuit.get("LineCode", "c").defined.file == tmp_path / "Sub" / "Codes.DSS"
    assert circuit.get("LineCode", "d").defined.line == 1
    # OpenDSS (on this system it matches names exactly) reads the same when spelled exactly.
    script.write_text(HEAD + "Redirect Sub/Codes.DSS\n")
    (tmp_path / "Sub" / "Codes.DSS").write_text("New Linecode.c nphases=1 r1=0.3\n")
    DSS = engine()
    run_until_solve(DSS, script)
    assert read_dss(script).get("LineCode", "c").props["R1"] == number(DSS, "LineCode.c", "R1")


def test_compile_moves_the_current_folder_and_redirect_returns(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "a.dss").write_text("New Linecode.a nphases=1\nRedirect deeper/c.dss\nNew Linecode.a2 nphases=1\n")
    (sub / "deeper").mkdir()
    (sub / "deeper" / "c.dss").write_text("New Linecode.c nphases=1\n")
    (sub / "b.dss").write_text("New Linecode.b nphases=2\n")
    (tmp_path / "b.dss").write_text("New Linecode.wrong nphases=3\n")
    # After the Compile, "b.dss" is sub/b.dss (OpenDSS stays in the compiled file's folder).
    circuit, DSS = both(tmp_path, HEAD + "Compile sub/a.dss\nRedirect b.dss\n")
    assert names(circuit, "LineCode") == {"a", "a2", "b", "c"}
    DSS.ActiveCircuit.SetActiveClass("LineCode")
    assert {n.lower() for n in DSS.ActiveClass.AllNames} == names(circuit, "LineCode")


def test_property_reference_and_the_first_solve_ends_the_circuit(tmp_path):
    script = tmp_path / "case.dss"
    script.write_text(
        HEAD + "New Line.l bus1=a bus2=b\nLine.l.length=5 units=ft\nClasses\nSolve\nNew Load.after bus1=a\n"
    )
    circuit = read_dss(script)
    DSS = engine()
    run_until_solve(DSS, script)
    line = circuit.get("Line", "l")
    assert line.props["Length"] == number(DSS, "Line.l", "Length") == 5.0
    assert line.props["Units"] == theirs(DSS, "Line.l", "Units") == "ft"
    assert names(circuit, "Load") == set()
    assert [n.text.lower() for n in circuit.notes] == ["classes", "solve"]
    assert [n.where.line for n in circuit.notes] == [5, 6]


def test_the_reader_stays_off_the_solve_import_path():
    code = "import sys, mgflow.cli; print('mgflow.dss' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


_NUMBERS = st.sampled_from(["0.5", "2", "3", "1e1", "-4", ".25", "7.5"])
_ARITHMETIC = st.sampled_from(["+", "-", "*", "/", "^", "sqr", "sqrt", "inv", "pi", "ln", "log10", "exp"])
_STACK = st.sampled_from(["swap", "rollup", "rolldn"])
# Trigonometry only on modest numbers: OpenDSS's runs in the x87's extended precision, whose
# digits differ from IEEE double's where the problem is ill-conditioned (tan near 90 degrees,
# sin of exp(30) degrees); the closed-form test covers tan.
_TRIG = st.sampled_from(["+", "-", "*", "sin", "cos", "asin", "acos", "atan", "atan2"])
_RPN_LINES = st.one_of(
    st.lists(st.one_of(_NUMBERS, _ARITHMETIC, _STACK), min_size=1, max_size=8),
    st.lists(st.one_of(_NUMBERS, _TRIG, _STACK), min_size=1, max_size=6),
)


@settings(max_examples=150, deadline=None)
@given(items=_RPN_LINES, quote=st.sampled_from(["()", '""', "''"]))
def test_random_rpn_equals_opendss(tmp_path_factory, items, quote):
    """Any RPN line OpenDSS evaluates to a finite number, mgflow evaluates to the same number."""
    tmp = tmp_path_factory.mktemp("rpn")
    expression = quote[0] + " ".join(items) + quote[1]
    script = tmp / "rpn.dss"
    script.write_text(HEAD + f"New Line.l bus1=a bus2=b length={expression}\n")
    DSS = engine()
    run_until_solve(DSS, script)
    text = theirs(DSS, "Line.l", "Length")
    assume(text != "----")  # OpenDSS's word for a value it cannot show (0/0)
    value = float(text)
    assume(math.isfinite(value))
    # Round-off only: OpenDSS's trigonometry runs in the x87's extended precision, so a result
    # that cancels to ~1e-16 (tan of 180 degrees) differs in its last digits.
    assert read_dss(script).get("Line", "l").props["Length"] == pytest.approx(value, rel=1e-12, abs=1e-12)


_ABBREVIABLE = [
    (cls, prop)
    for cls in ("Line", "LineCode", "Load", "Generator", "Vsource", "Capacitor", "Reactor")
    for prop in CLASSES[cls.lower()].props
    if CLASSES[cls.lower()].kinds[prop] == "real" and prop not in ("BaseFreq",)
]


@settings(max_examples=60, deadline=None)
@given(target=st.sampled_from(_ABBREVIABLE), cut=st.integers(1, 12))
def test_random_property_prefixes_resolve_as_opendss_resolves_them(tmp_path_factory, target, cut):
    """A property written as any prefix of its name lands where OpenDSS puts it."""
    cls, prop = target
    prefix = prop[:cut]
    spec = CLASSES[cls.lower()]
    resolved = spec.resolve(prefix)
    assume(spec.kinds[resolved] == "real")
    # A source's short-circuit level of 0.375 MVA (or kA) leaves OpenDSS no real R0: it refuses it.
    assume((cls, resolved) not in {("Vsource", p) for p in ("MVASC3", "MVASC1", "Isc3", "Isc1")})
    tmp = tmp_path_factory.mktemp("abbrev")
    script = tmp / "abbrev.dss"
    name = "source" if cls == "Vsource" else "x"
    verb = "Edit" if cls == "Vsource" else "New"
    script.write_text(HEAD + f"{verb} {cls}.{name} {prefix}=0.375\n")
    DSS = engine()
    run_until_solve(DSS, script)
    assert read_dss(script).get(cls, name).props[resolved] == 0.375
    assert number(DSS, f"{cls}.{name}", resolved) == 0.375, (prefix, resolved)
