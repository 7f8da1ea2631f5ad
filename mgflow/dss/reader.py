"""Read an OpenDSS script as OpenDSS runs it, up to its first Solve, into a DssCircuit.

The commands follow OpenDSS's Executive: a command is resolved by its whole name, else by the
first command (in OpenDSS's order) that begins with what was written; ``class.name.prop=value``
edits a property directly. Commands that build the circuit are carried out, solution, report and
plot commands are kept as notes, and any other command that would change the circuit is refused
with its file and line.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from mgflow.dss import tokens as tk
from mgflow.dss.classes import CLASSES, DssClass, Value, find_class
from mgflow.dss.model import BusSpec, DssCircuit, DssObject, Note, ShapeFile, Where
from mgflow.errors import CaseError

# OpenDSS's commands in its order: an abbreviation means the first of these it begins.
_COMMANDS = (  # noqa: SIM905 (OpenDSS's names in its order, one string to read)
    "New Edit More M ~ Select Save Show Solve Enable Disable Plot Reset Compile Set Dump Open Close // "
    "Redirect Help Quit ? Next Panel Sample Clear About Calcvoltagebases SetkVBase BuildY Get Init Export "
    "Fileedit Voltages Currents Powers Seqvoltages Seqcurrents Seqpowers Losses Phaselosses Cktlosses "
    "Allocateloads Formedit Totals Capacity Classes Userclasses Zsc Zsc10 ZscRefresh Ysc puvoltages "
    "VarValues Varnames Buscoords MakeBusList MakePosSeq Reduce Interpolate AlignFile TOP Rotate Vdiff "
    "Summary Distribute DI_plot Comparecases YearlyCurves CD Visualize CloseDI DOScmd Estimate "
    "Reconductor _InitSnap _SolveNoControl _SampleControls _DoControlActions _ShowControlQueue "
    "_SolveDirect _SolvePFlow AddBusMarker Guids SetLoadAndGenKV CvrtLoadshapes NodeDiff Rephase SetBusXY "
    "UpdateStorage Obfuscate LatLongCoords BatchEdit Pstcalc Variable ReprocessBuses ClearBusMarkers "
    "RelCalc var Cleanup FinishTimeStep NodeList Connect Disconnect"
).split()

# Commands that would change the circuit in a way the reader does not carry out.
_REFUSED = frozenset(
    c.lower()
    for c in (  # noqa: SIM905
        "Open Close SetkVBase Allocateloads MakePosSeq Reduce Distribute CD DOScmd Reconductor "
        "SetLoadAndGenKV Rephase SetBusXY UpdateStorage Obfuscate Variable var Connect Disconnect"
    ).split()
)

# OpenDSS's Set options in its order (abbreviations resolve against this order).
_OPTIONS = (  # noqa: SIM905 (OpenDSS's names in its order, one string to read)
    "type element hour sec year frequency stepsize mode random number time class object circuit editor "
    "tolerance maxiterations h Loadmodel Loadmult normvminpu normvmaxpu emergvminpu emergvmaxpu %mean "
    "%stddev LDCurve %growth Genkw Genpf CapkVAR Addtype Allowduplicates Zonelock UEweight Lossweight "
    "UEregs Lossregs Voltagebases Algorithm Trapezoidal Autobuslist Controlmode Tracecontrol Genmult "
    "Defaultdaily Defaultyearly Allocationfactors Cktmodel Pricesignal Pricecurve Terminal Basefrequency "
    "Harmonics Maxcontroliter Bus Datapath KeepList ReduceOption DemandInterval %Normal DIVerbose "
    "Casename Markercode Nodewidth Log Recorder Overloadreport Voltexceptionreport Cfactors Showexport "
    "Numallociterations DefaultBaseFrequency Markswitches Switchmarkercode Daisysize Marktransformers "
    "TransMarkerCode TransMarkerSize LoadShapeClass EarthModel QueryLog MarkCapacitors MarkRegulators "
    "MarkPVSystems MarkStorage CapMarkerCode RegMarkerCode PVMarkerCode StoreMarkerCode CapMarkerSize "
    "RegMarkerSize PVMarkerSize StoreMarkerSize NeglectLoadY MarkFuses FuseMarkerCode FuseMarkerSize "
    "MarkReclosers RecloserMarkerCode RecloserMarkerSize RegistryUpdate MarkRelays RelayMarkerCode "
    "RelayMarkerSize ProcessTime TotalTime StepTime SampleEnergyMeters MinIterations DSSVisualizationTool"
).split()
# Options that rescale or rebuild elements; the reader does not carry them out.
_REFUSED_OPTIONS = frozenset(("allocationfactors", "cfactors"))

_EARTH_MODELS = {"c": "carson", "f": "fullcarson", "d": "deri"}
_UNITS = {"no": "none", "mi": "mi", "kf": "kft", "km": "km", "m": "m", "me": "m", "ft": "ft", "in": "in"}
_UNITS.update({"cm": "cm", "mm": "mm"})
_SHAPE_FILE = re.compile(r"\s*(file|sngfile|dblfile)\s*=\s*(.+?)\s*$", re.IGNORECASE)
_BUS_PROPS = frozenset(("Bus1", "Bus2", "Bus", "Buses"))
_DEFAULT_FREQUENCY_HZ = 60.0
_LINE_IMPEDANCES = frozenset(["R1", "X1", "R0", "X0", "C1", "C0", "RMatrix", "XMatrix", "CMatrix", "B1", "B0"])
_SWITCH: dict[str, Value] = {"R1": 1.0, "X1": 1.0, "R0": 1.0, "X0": 1.0, "C1": 1.1, "C0": 1.0, "Length": 0.001}
_SWITCH["Units"] = "none"
# OpenDSS stamps an object's base frequency from the circuit's at creation; a monitor keeps 60 Hz.
_UNSTAMPED = frozenset(("Monitor",))
_STAMPED = frozenset(("BaseFreq", "Frequency"))  # a source's frequency too


@dataclass
class DssError(CaseError):
    """A script that OpenDSS would refuse or that the reader does not carry out: names the file
    and line (``file`` is ``path:line``), the class (``table``), the object (``row``) and the
    property (``key``)."""

    line: int | None = None


def _resolve(names: tuple[str, ...] | list[str], word: str) -> str | None:
    """OpenDSS's command-list lookup: the whole name (any case), else the first that begins with it."""
    low = word.lower()
    for n in names:
        if n.lower() == low:
            return n
    return next((n for n in names if n.lower().startswith(low)), None)


def find_file(base: Path, written: str) -> Path | None:
    """A file named in a script: relative to the script's folder, backslashes as separators,
    each part matched case-insensitively where the exact name is absent (the published feeders
    were written on Windows); OpenDSS's ``.dss`` is tried where the name has no extension."""
    candidates = [written.strip().replace("\\", "/")]
    if "." not in Path(candidates[0]).name:
        candidates.append(candidates[0] + ".dss")
    for text in candidates:
        path = Path(text)
        path = path if path.is_absolute() else base / path
        if path.is_file():
            return path
        found = _case_insensitive(path)
        if found is not None:
            return found
    return None


def _case_insensitive(path: Path) -> Path | None:
    current = Path(path.anchor) if path.is_absolute() else Path()
    for part in path.parts[1:] if path.is_absolute() else path.parts:
        exact = current / part
        if exact.exists() or part in (".", ".."):
            current = exact
            continue
        if not current.is_dir():
            return None
        match = next((p for p in sorted(current.iterdir()) if p.name.lower() == part.lower()), None)
        if match is None:
            return None
        current = match
    return current if current.is_file() else None


@dataclass
class _Obj:
    spec: DssClass
    name: str
    where: Where
    props: dict[str, Value] = field(default_factory=dict)
    enabled: bool = True
    active_index: int = 0  # the winding (conductor) that singular per-winding names set
    bus2_given: bool = False

    def get(self, prop: str) -> Value:
        if prop in self.props:
            return self.props[prop]
        return self.spec.defaults.get(prop)

    def put(self, prop: str, value: Value) -> None:
        self.props.pop(prop, None)  # re-set moves to the end: the order is the order last set
        self.props[prop] = value


def _key(cls: str, name: str) -> str:
    return f"{cls.lower()}.{name.lower()}"


class _Reader:
    def __init__(self, source: Path) -> None:
        self.source = source
        self.objects: dict[str, _Obj] = {}
        self.active: _Obj | None = None
        self.last_class: DssClass | None = None
        self.circuit_name: str | None = None
        self.default_frequency_hz = _DEFAULT_FREQUENCY_HZ
        self.frequency_hz = _DEFAULT_FREQUENCY_HZ
        self.voltage_bases_kv: tuple[float, ...] = ()
        self.earth_model = "deri"
        self.calc_voltage_bases = False
        self.options: dict[str, str] = {}
        self.notes: list[Note] = []
        self.solved = False
        self.where = Where(source, 0)
        self.folder = source.parent  # OpenDSS's current folder: relative file names start here
        self.depth = 0

    # ---- errors -------------------------------------------------------------------------------
    def error(self, message: str, obj: _Obj | None = None, key: str | None = None) -> DssError:
        return DssError(
            message,
            file=str(self.where),
            table=obj.spec.name if obj else None,
            row=obj.name if obj else None,
            key=key,
            line=self.where.line,
        )

    # ---- files --------------------------------------------------------------------------------
    def run_file(self, path: Path) -> None:
        if self.depth > 50:
            raise self.error(f"redirects nested more than 50 deep at {path}")
        try:
            text = path.read_text(encoding="utf-8-sig")
        except UnicodeDecodeError:
            text = path.read_text(encoding="latin-1")
        self.depth += 1
        in_block = False
        for number, line in enumerate(text.splitlines(), start=1):
            if self.solved:
                break
            self.where = Where(path, number)
            # OpenDSS: a block comment opens with "/*" at the very start of a line and closes on
            # the line that holds "*/" (that whole line is skipped).
            if not in_block and line.startswith("/*"):
                in_block = True
            if in_block:
                in_block = "*/" not in line
                continue
            self.command(line)
        self.depth -= 1

    # ---- commands -----------------------------------------------------------------------------
    def command(self, line: str) -> None:
        params = tk.parameters(line)
        if not params:
            return
        first = params[0]
        if first.name:
            self.property_reference(first, params[1:])
            return
        verb = _resolve(_COMMANDS, first.text)
        if verb is None:
            raise self.error(f'unknown command "{first.text}"')
        self.dispatch(verb.lower(), params[1:], line)

    def dispatch(self, verb: str, rest: list[tk.Token], line: str) -> None:
        handlers: dict[str, Callable[[list[tk.Token]], None]] = {
            "new": self.new,
            "edit": self.edit_command,
            "more": self.more,
            "m": self.more,
            "~": self.more,
            "select": self.select,
            "set": self.set_options,
            "enable": lambda r: self.enable(r, True),
            "disable": lambda r: self.enable(r, False),
            "batchedit": self.batchedit,
            "redirect": self.redirect,
            "compile": lambda r: self.redirect(r, compile_=True),
            "clear": lambda r: self.clear(),
            "calcvoltagebases": lambda r: self.calcv(),
            "//": lambda r: None,
        }
        if verb in handlers:
            handlers[verb](rest)
        elif verb == "solve":
            self.options.update(self.option_values(rest))
            self.notes.append(Note(self.where, line.strip()))
            self.solved = True
        elif verb in _REFUSED:
            raise self.error(f'the command "{line.strip()}" changes the circuit and is not supported')
        else:
            self.notes.append(Note(self.where, line.strip()))

    def need_circuit(self) -> None:
        if self.circuit_name is None:
            raise self.error('no circuit yet: "New Circuit.name" must come first')

    def class_and_name(self, rest: list[tk.Token]) -> tuple[DssClass, str, list[tk.Token]]:
        if not rest:
            raise self.error("an object Class.name was expected")
        head = rest[0]
        if head.name and not "object".startswith(head.name.lower()):
            raise self.error(f'object=Class.name expected as the first parameter, not "{head.name}="')
        cls_name, dot, name = head.text.partition(".")
        if not dot:
            if self.last_class is None:
                raise self.error(f'"{head.text}" names no class')
            return self.last_class, head.text, rest[1:]
        spec = find_class(cls_name)
        if spec is None and cls_name.lower() != "circuit":
            raise self.error(_unknown_class(cls_name), key=None)
        if spec is None:
            return _CIRCUIT, name, rest[1:]
        self.last_class = spec
        return spec, name, rest[1:]

    def new(self, rest: list[tk.Token]) -> None:
        spec, name, params = self.class_and_name(rest)
        if spec is _CIRCUIT:
            self.new_circuit(name, params)
            return
        self.need_circuit()
        obj = self.objects.get(_key(spec.name, name))
        if obj is None:
            obj = _Obj(spec, name, self.where)
            for prop in _STAMPED & set(spec.props) if spec.name not in _UNSTAMPED else ():
                obj.put(prop, self.frequency_hz)  # OpenDSS stamps the circuit's frequency at creation
            self.objects[_key(spec.name, name)] = obj
        else:
            self.notes.append(Note(self.where, f"New {obj.spec.name}.{name}: already defined, edited"))
        self.active = obj
        self.edit(obj, params)

    def new_circuit(self, name: str, params: list[tk.Token]) -> None:
        if self.circuit_name is not None:
            # OpenDSS holds one circuit: a second one without a Clear redefines the first's source.
            raise self.error(f'a second circuit "{name}" without a Clear before it')
        self.circuit_name = name
        self.frequency_hz = self.default_frequency_hz
        self.new([tk.Token("", "vsource.source", False), tk.Token("Bus1", "SourceBus", False), *params])

    def edit_command(self, rest: list[tk.Token]) -> None:
        spec, name, params = self.class_and_name(rest)
        if spec is _CIRCUIT:
            return
        self.active = self.existing(spec, name)
        self.edit(self.active, params)

    def existing(self, spec: DssClass, name: str, user: _Obj | None = None, key: str | None = None) -> _Obj:
        """An object already defined; else the error names the object and property referring to it."""
        obj = self.objects.get(_key(spec.name, name))
        if obj is None:
            raise self.error(f"{spec.name}.{name} is not defined", user, key)
        return obj

    def more(self, rest: list[tk.Token]) -> None:
        if self.active is None:
            raise self.error("a continuation (~, more) with no object being defined")
        self.edit(self.active, rest)

    def select(self, rest: list[tk.Token]) -> None:
        spec, name, _ = self.class_and_name(rest)
        self.active = self.existing(spec, name)

    def property_reference(self, first: tk.Token, rest: list[tk.Token]) -> None:
        # OpenDSS: "class.name.prop=value", "name.prop=value" (last class) or "prop=value" (active).
        parts = first.name.split(".")
        if len(parts) >= 3:
            spec = find_class(parts[0])
            if spec is None:
                raise self.error(_unknown_class(parts[0]))
            obj = self.existing(spec, ".".join(parts[1:-1]))
        elif len(parts) == 2:
            if self.last_class is None:
                raise self.error(f'"{first.name}" names no class')
            obj = self.existing(self.last_class, parts[0])
        elif self.active is not None:
            obj = self.active
        else:
            raise self.error(f'unknown command "{first.name}={first.text}"')
        self.active = obj
        # OpenDSS rebuilds the line as prop="value": the value is read as a quoted token.
        self.edit(obj, [tk.Token(parts[-1], first.text, True), *rest])

    def enable(self, rest: list[tk.Token], on: bool) -> None:
        spec, name, _ = self.class_and_name(rest)
        if spec is _CIRCUIT or not spec.is_element:
            return
        targets = [o for o in self.objects.values() if o.spec is spec] if name == "*" else [self.existing(spec, name)]
        for obj in targets:
            obj.enabled = on

    def batchedit(self, rest: list[tk.Token]) -> None:
        spec, pattern, params = self.class_and_name(rest)
        if spec is _CIRCUIT:
            return
        try:
            regex = re.compile(pattern, re.IGNORECASE)
        except re.error as exc:
            raise self.error(f'batchedit pattern "{pattern}" is not a regular expression: {exc}') from exc
        for obj in [o for o in self.objects.values() if o.spec is spec and regex.search(o.name)]:
            self.edit(obj, params)

    def redirect(self, rest: list[tk.Token], compile_: bool = False) -> None:
        # OpenDSS reads a redirected file from its own folder, then returns to the folder it was
        # in; a compiled file's folder stays the current one after it.
        if not rest:
            return
        path = find_file(self.folder, rest[0].text)
        if path is None:
            raise self.error(f'redirect file "{rest[0].text}" not found (from {self.folder})')
        saved = (self.where, self.folder)
        self.folder = path.parent
        self.run_file(path)
        self.where = saved[0]
        if not compile_:
            self.folder = saved[1]

    def clear(self) -> None:
        keep = (self.source, self.where, self.folder, self.depth, self.default_frequency_hz)
        self.__init__(self.source)  # type: ignore[misc]  # Clear: everything as at the start
        self.source, self.where, self.folder, self.depth, self.default_frequency_hz = keep
        self.frequency_hz = self.default_frequency_hz

    def calcv(self) -> None:
        self.need_circuit()
        self.calc_voltage_bases = True

    # ---- Set ----------------------------------------------------------------------------------
    def option_values(self, rest: list[tk.Token]) -> dict[str, str]:
        out: dict[str, str] = {}
        for tok in rest:
            option = _resolve(_OPTIONS, tok.name) if tok.name else None
            if option is None:
                raise self.error(f'unknown option "{tok.name or tok.text}"', key=tok.name or tok.text)
            if option.lower() in _REFUSED_OPTIONS:
                raise self.error(f'the option "{option}" rescales elements and is not supported', key=option)
            out[option] = tok.text
            self.apply_option(option.lower(), tok)
        return out

    def set_options(self, rest: list[tk.Token]) -> None:
        self.options.update(self.option_values(rest))

    def apply_option(self, option: str, tok: tk.Token) -> None:
        try:
            if option == "voltagebases":
                self.voltage_bases_kv = tk.reals(tok)
            elif option == "earthmodel":
                self.earth_model = _EARTH_MODELS.get(tok.text[:1].lower(), "carson")
            elif option == "defaultbasefrequency":
                self.default_frequency_hz = tk.real(tok)
                self.frequency_hz = self.default_frequency_hz
            elif option == "basefrequency":
                self.frequency_hz = tk.real(tok)
        except tk.TokenError as exc:
            raise self.error(str(exc), key=option) from exc

    # ---- properties ---------------------------------------------------------------------------
    def edit(self, obj: _Obj, params: list[tk.Token]) -> None:
        pointer = -1
        for tok in params:
            if tok.name:
                prop = obj.spec.resolve(tok.name)
                if prop is None:
                    raise self.error(f'unknown property "{tok.name}"', obj, tok.name)
                pointer = obj.spec.props.index(prop)
            else:
                pointer += 1
                if pointer >= len(obj.spec.props):
                    raise self.error(f'too many values: "{tok.text}" has no property to go to', obj)
                prop = obj.spec.props[pointer]
            try:
                self.set_property(obj, prop, tok)
            except tk.TokenError as exc:
                raise self.error(_value_error(exc, tok, obj.spec.kinds[prop]), obj, prop) from exc

    def set_property(self, obj: _Obj, prop: str, tok: tk.Token) -> None:
        spec = obj.spec
        prop = spec.synonyms.get(prop, prop)
        if prop == "Like":
            self.like(obj, tok.text)
            obj.put(prop, tok.text)  # where it came in the order matters (a LineGeometry's reduce)
            return
        if prop == "Enabled":
            obj.enabled = tk.yes(tok.text)
        if spec.indexed is not None and self.set_indexed(obj, prop, tok):
            return
        value = self.parse(obj, prop, tok)
        obj.put(prop, value)
        self.after_set(obj, prop, value)

    def set_indexed(self, obj: _Obj, prop: str, tok: tk.Token) -> bool:
        ix = obj.spec.indexed
        assert ix is not None
        if prop == ix.index:
            index = tk.integer(tok)
            count = _int(obj.get(ix.count))
            if not 1 <= index <= count:
                raise tk.TokenError(f"{prop}={index} is outside 1..{count}")
            obj.active_index = index - 1
            return True
        if prop == ix.count:
            obj.put(prop, tk.integer(tok))
            self.size_indexed(obj)
            return True
        self.size_indexed(obj)
        if prop in ix.defaults:
            values = list(_tuple(obj.props[prop]))
            values[obj.active_index] = self.parse(obj, prop, tok)
            obj.put(prop, tuple(values))
            return True
        if prop in ix.plurals:
            single = ix.plurals[prop]
            given = _tuple(self.parse(obj, prop, tok))
            values = list(_tuple(obj.props[single]))
            for i, v in enumerate(given[: len(values)]):
                values[i] = v
            obj.put(single, tuple(values))
            # OpenDSS walks every winding (conductor) setting an array: the last stays active
            obj.active_index = len(values) - 1
            return True
        if prop == "%LoadLoss":
            # OpenDSS splits the load loss evenly between the first two windings' %R.
            loss = tk.real(tok)
            values = list(_tuple(obj.props["%R"]))
            values[0] = values[1] = loss / 2.0
            obj.put("%R", tuple(values))
            obj.put(prop, loss)
            return True
        return False

    def size_indexed(self, obj: _Obj) -> None:
        ix = obj.spec.indexed
        assert ix is not None
        count = _int(obj.get(ix.count))
        for prop, default in ix.defaults.items():
            old = _tuple(obj.props.get(prop, ()))
            if len(old) != count:
                obj.props[prop] = (old + (default,) * count)[:count]

    def parse(self, obj: _Obj, prop: str, tok: tk.Token) -> Value:
        kind = obj.spec.kinds[prop]
        if kind == "real":
            return tk.real(tok)
        if kind == "int":
            return tk.integer(tok)
        if kind == "bool":
            return tk.yes(tok.text)
        if kind == "bus":
            return parse_bus(tok.text)
        if kind == "buses":
            return tuple(parse_bus(s) for s in tk.strings(tok))
        if kind == "units":
            return _UNITS.get(tok.text[:2].lower(), "none")
        if kind == "conn":
            return connection(tok.text)
        if kind == "conns":
            return tuple(connection(s) for s in tk.strings(tok))
        if kind == "reals":
            return self.reals_or_file(tok)
        if kind == "strs":
            return tk.strings(tok)
        if kind == "matrix":
            order_prop = "NPhases" if "NPhases" in obj.spec.props else "Phases"
            return tk.symmetric(tk.matrix_rows(tok), _int(obj.get(order_prop)))
        return tok.text

    def reals_or_file(self, tok: tk.Token) -> Value:
        m = _SHAPE_FILE.match(tok.text)
        if m is None:
            return tk.reals(tok)
        path = find_file(self.folder, m.group(2))
        if path is None:
            raise tk.TokenError(f'the file "{m.group(2)}" was not found')
        return ShapeFile(path, m.group(1).lower())

    def after_set(self, obj: _Obj, prop: str, value: Value) -> None:
        name = obj.spec.name
        if prop == "Phases" and isinstance(value, int) and value < 1:
            raise self.error(f"{value} phases: an element has at least one", obj, prop)
        if prop == "Bus1" and name in ("Capacitor", "Reactor", "Vsource") and not obj.bus2_given:
            # OpenDSS: the second terminal defaults to the first's bus, every conductor grounded.
            assert isinstance(value, BusSpec)
            obj.props["Bus2"] = BusSpec(value.name, (0,) * _int(obj.get("Phases")))
        elif prop == "Bus2":
            obj.bus2_given = True
        elif name == "Line" and prop in _LINE_IMPEDANCES:
            obj.props["Units"] = "none"  # OpenDSS: impedances given on the line are per its length as written
        elif name == "Line" and prop == "Switch" and value:
            # OpenDSS's switch: a short line (0.001) of unit sequence impedances
            for p, v in _SWITCH.items():
                obj.put(p, v)
        elif name == "Line" and prop in ("LineCode", "Geometry"):
            library = self.existing(_LIBRARY[prop], str(value), obj, prop)
            obj.put("Phases", library.get("NPhases"))
        elif name == "Transformer" and prop == "XfmrCode":
            self.fetch_xfmrcode(obj, self.existing(_LIBRARY[prop], str(value), obj, prop))
            obj.put(prop, value)

    def copy_from(self, obj: _Obj, other: _Obj) -> None:
        for prop, value in other.props.items():
            if prop in obj.spec.kinds and prop not in _BUS_PROPS | {"Like", "BaseFreq"}:
                obj.put(prop, value)
        if obj.spec.indexed is not None:
            self.size_indexed(obj)

    def fetch_xfmrcode(self, obj: _Obj, code: _Obj) -> None:
        """Transformer.pas's FetchXfmrCode: every value of the code, those it left at their
        defaults included, replaces the transformer's (a property the transformer set before
        XfmrCode= is overwritten, as dss-python shows); the code's own, in its order, last."""
        self.size_indexed(code)  # its windings' values, set or not
        for prop, value in code.spec.defaults.items():
            if prop not in code.props and prop in obj.spec.kinds:
                obj.put(prop, value)
        self.copy_from(obj, code)

    def like(self, obj: _Obj, name: str) -> None:
        self.copy_from(obj, self.existing(obj.spec, name, obj, "Like"))

    # ---- the result ---------------------------------------------------------------------------
    def check_regcontrols(self) -> None:
        """A RegControl on a transformer or winding that is not there, named at its own line (as
        OpenDSS's RegControl refuses it once the script is read)."""
        for obj in self.objects.values():
            self.where = obj.where
            if obj.spec.name == "RegControl":
                name = obj.get("Transformer")
                if name is None:
                    raise self.error("no transformer= given", obj, "Transformer")
                windings = _int(self.existing(CLASSES["transformer"], str(name), obj, "Transformer").get("Windings"))
                for key in ("Winding", "TapWinding"):
                    k = obj.get(key)
                    if isinstance(k, int) and not 1 <= k <= windings:
                        raise self.error(f"winding {k}: Transformer.{name} has windings 1-{windings}", obj, key)

    def circuit(self) -> DssCircuit:
        if self.circuit_name is None:
            raise DssError("the script defines no circuit", file=str(self.source))
        self.check_regcontrols()
        return DssCircuit(
            name=self.circuit_name,
            source=self.source,
            base_frequency_hz=self.frequency_hz,
            voltage_bases_kv=self.voltage_bases_kv,
            earth_model=self.earth_model,
            calc_voltage_bases=self.calc_voltage_bases,
            objects=tuple(
                DssObject(o.spec.name, o.name, MappingProxyType(dict(o.props)), o.where, o.enabled)
                for o in self.objects.values()
            ),
            options=MappingProxyType(dict(self.options)),
            notes=tuple(self.notes),
        )


_CIRCUIT = DssClass("Circuit", (), {})
# The library classes a Line or Transformer property names an object of.
_LIBRARY = {"LineCode": CLASSES["linecode"], "Geometry": CLASSES["linegeometry"], "XfmrCode": CLASSES["xfmrcode"]}


# The array kinds of property (classes.py names the kinds), in a message's words.
_ARRAY_WORDS = {"reals": "numbers", "strs": "names", "buses": "buses", "conns": "connections", "matrix": "a matrix"}


def _value_error(exc: tk.TokenError, tok: tk.Token, kind: str) -> str:
    """A value's error, saying where the value swallowed the properties after it (a bracket or
    quote left open: OpenDSS reads on to its close)."""
    message = str(exc)
    if kind in _ARRAY_WORDS:
        message += f" in {'an array of ' if kind != 'matrix' else ''}{_ARRAY_WORDS[kind]}"
    if "=" in tok.text:
        message += f" (the value {tok.text!r} runs on over the next property: a bracket or quote left open?)"
    return message


def _int(value: Value) -> int:
    assert isinstance(value, int), value
    return value


def _tuple(value: Value) -> tuple[Value, ...]:
    assert isinstance(value, tuple), value
    return value


def parse_bus(text: str) -> BusSpec:
    """``671.1.2.3`` -> BusSpec('671', (1, 2, 3)); the nodes must be integers."""
    name, dot, rest = text.partition(".")
    if not dot:
        return BusSpec(text.strip())
    nodes: list[int] = []
    for part in rest.split("."):
        if part == "":
            break  # OpenDSS's node scan stops at an empty node
        if not part.strip().lstrip("+-").isdigit():
            raise tk.TokenError(f'bus "{text}": node "{part}" is not an integer')
        nodes.append(int(part))
    return BusSpec(name.strip(), tuple(nodes))


def connection(text: str) -> str:
    """OpenDSS's connection words: y, wye, ln -> wye; d, delta, ll -> delta."""
    low = text.lower()
    if low[:1] in ("y", "w") or low[:2] == "ln":
        return "wye"
    if low[:1] == "d" or low[:2] == "ll":
        return "delta"
    raise tk.TokenError(f'a connection (wye or delta) was expected, not "{text}"')


def _unknown_class(name: str) -> str:
    """OpenDSS has classes mgflow does not read (Storage, InvControl, ...): the message lists
    those it does, so that a misspelt one and an unread one are both plain."""
    known = ", ".join(sorted(spec.name for spec in CLASSES.values()))
    return f'unknown class "{name}" (the classes read: Circuit, {known})'


def read_dss(path: str | Path) -> DssCircuit:
    """The circuit an OpenDSS script defines at its first Solve (or its end)."""
    source = Path(path)
    if not source.is_file():
        raise DssError("no such file", file=str(source))
    reader = _Reader(source)
    reader.run_file(source)
    return reader.circuit()
