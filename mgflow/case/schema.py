"""The one declarative schema of the case format.

Every key's type, unit, default and meaning lives here. The reader validates against it,
fills defaults from it, rejects keys it does not list, and ``mgflow.case.docs`` renders
the format reference from it. Cross-key rules that a single key cannot express are
stated in ``Key.rules`` (for the docs) and enforced in ``mgflow.case.validate``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final

from mgflow.case.keys import ANY as ANY
from mgflow.case.keys import FLAG as FLAG
from mgflow.case.keys import GROUP as GROUP
from mgflow.case.keys import NONNEGATIVE as NONNEGATIVE
from mgflow.case.keys import NUMBER as NUMBER
from mgflow.case.keys import NUMBER_LIST as NUMBER_LIST
from mgflow.case.keys import PAIR as PAIR
from mgflow.case.keys import PHASE_NUMBER as PHASE_NUMBER
from mgflow.case.keys import POSITIVE as POSITIVE
from mgflow.case.keys import REQUIRED as REQUIRED
from mgflow.case.keys import ROWS as ROWS
from mgflow.case.keys import STRING as STRING
from mgflow.case.keys import STRING_LIST as STRING_LIST
from mgflow.case.keys import Key as Key
from mgflow.kinds import IMPEDANCE_LOAD, LINE_MODELS, LOAD_KINDS, SOURCE_KINDS, UNIT_KINDS, line_model_text, merged_keys
from mgflow.kinds import current_load as _current_load
from mgflow.kinds import power_load as _power_load
from mgflow.kinds import zip_load as _zip_load
from mgflow.kinds.base import POWER_LAG_S as POWER_LAG_S
from mgflow.kinds.opendss_loads import OPENDSS_LOAD_KINDS as _OPENDSS_LOAD_KINDS
from mgflow.phase.lines import KM_PER_KFT as _KM_PER_KFT
from mgflow.phase.lines import OPENDSS_RG_OHM_PER_UNIT as _RG
from mgflow.phase.lines import OPENDSS_XG_OHM_PER_UNIT as _XG


def _impedance_keys(what: str) -> tuple[Key, ...]:
    return (
        Key("r_ohm", NUMBER, f"{what} series resistance per phase", "ohm", sign=NONNEGATIVE),
        Key(
            "l_mh",
            NUMBER,
            f"{what} series inductance per phase; its reactance follows the frequency",
            "mH",
            sign=NONNEGATIVE,
        ),
        Key(
            "x_ohm",
            NUMBER,
            f"{what} series reactance per phase at f* (L = x / omega*)",
            "ohm",
            sign=NONNEGATIVE,
        ),
        Key("r_pu", NUMBER, f"{what} series resistance, instead of r_ohm", "p.u."),
        Key(
            "x_pu",
            NUMBER,
            f"{what} series reactance at f*, instead of l_mh/x_ohm; follows the frequency",
            "p.u.",
        ),
        Key(
            "c_uf",
            NUMBER,
            "total shunt capacitance per phase, half at each end",
            "uF",
            sign=NONNEGATIVE,
        ),
    )


_IMPEDANCE_RULES = (
    "Give the resistance as r_ohm or r_pu (not both; absent means 0) and the reactance as "
    "one of l_mh, x_ohm, x_pu (absent means 0); the series impedance must not be zero.",
    "Values in ohm and mH are physical elements and must be >= 0; r_pu and x_pu may be "
    "negative (network equivalents, as in MATPOWER cases).",
)

BASE = Key(
    "base",
    GROUP,
    "per-unit bases",
    default=REQUIRED,
    keys=(
        Key("s_kva", NUMBER, "three-phase power base", "kVA", REQUIRED, POSITIVE),
        Key(
            "v_kv",
            NUMBER,
            "line-to-line RMS voltage base; may be absent only where nothing needs it (values all in p.u., "
            "no units): kV is then not reported",
            "kV",
            sign=POSITIVE,
        ),
        Key("f_hz", NUMBER, "nominal frequency f*, omega* = 2 pi f*", "Hz", 50.0, POSITIVE),
    ),
)

BUSES = Key(
    "buses",
    ROWS,
    "network buses",
    default=REQUIRED,
    keys=(
        Key("id", STRING, "unique id (unique across all tables)", default=REQUIRED),
        Key("vmin_pu", NUMBER, "lower voltage limit (reported)", "p.u.", sign=POSITIVE),
        Key("vmax_pu", NUMBER, "upper voltage limit (reported)", "p.u.", sign=POSITIVE),
        Key(
            "v_base_kv",
            NUMBER,
            "voltage base of this bus when it differs from base.v_kv (multi-voltage cases)",
            "kV",
            sign=POSITIVE,
        ),
        Key(
            "v_start_pu",
            NUMBER,
            "start of the Newton iteration with --init file (MATPOWER's VM); absent: 1",
            "p.u.",
            sign=POSITIVE,
        ),
        Key(
            "angle_start_deg",
            NUMBER,
            "start of the Newton iteration with --init file (MATPOWER's VA); absent: the flat start's",
            "deg",
        ),
        Key("gs_kw", NUMBER, "shunt conductance, as the power it draws at 1 p.u.", "kW"),
        Key(
            "bs_kvar",
            NUMBER,
            "shunt susceptance, as the reactive power it injects at 1 p.u. and f*: > 0 a capacitor (B "
            "proportional to the frequency), < 0 a reactor, a fixed inductance (B inversely proportional to it)",
            "kvar",
        ),
    ),
    rules=("Every bus must be connected to something (a line, feeder, load, source or unit).",),
)

LINES = Key(
    "lines",
    ROWS,
    "series branches between two buses",
    keys=(
        Key("id", STRING, "unique id", default=REQUIRED),
        Key("from", STRING, "from bus", default=REQUIRED, refers_to="bus"),
        Key("to", STRING, "to bus", default=REQUIRED, refers_to="bus"),
        *_impedance_keys("line"),
        Key("b_pu", NUMBER, "total shunt susceptance at f*, half at each end", "p.u."),
        Key("s_max_kva", NUMBER, "thermal limit (reported)", "kVA", sign=POSITIVE),
        Key(
            "tap_ratio",
            NUMBER,
            "off-nominal turns ratio at the from end (transformer)",
            "p.u.",
            1.0,
            POSITIVE,
        ),
        Key("shift_deg", NUMBER, "phase shift of the from end (transformer)", "deg", 0.0),
        Key(
            "model",
            STRING,
            "short: series RL, no charging; pi: series RL with c_uf/b_pu split to the ends; "
            "distributed: the telegrapher's equations solved exactly from the per-km keys ("
            + line_model_text()
            + "). Absent: pi where a charging is given, else short",
            choices=tuple(LINE_MODELS),
        ),
        Key("length_km", NUMBER, "length (model: distributed)", "km", sign=POSITIVE),
        Key(
            "r_ohm_per_km",
            NUMBER,
            "series resistance per phase per km (model: distributed; absent means 0)",
            "ohm/km",
            sign=NONNEGATIVE,
        ),
        Key("l_mh_per_km", NUMBER, "series inductance per phase per km (model: distributed)", "mH/km", sign=POSITIVE),
        Key("c_uf_per_km", NUMBER, "shunt capacitance per phase per km (model: distributed)", "uF/km", sign=POSITIVE),
    ),
    rules=(
        *_IMPEDANCE_RULES,
        "from and to must differ; give c_uf or b_pu, not both.",
        "model: distributed takes length_km, l_mh_per_km, c_uf_per_km (and r_ohm_per_km, default 0) "
        "instead of the lumped keys; the per-km keys are for it alone; a short line has no charging.",
    ),
)

LOADS = Key(
    "loads",
    ROWS,
    "loads: power loads (p_kw/q_kvar) or impedance loads (r_ohm/l_mh/x_ohm)",
    keys=(
        Key("id", STRING, "unique id", default=REQUIRED),
        Key("bus", STRING, "bus the load is on", default=REQUIRED, refers_to="bus"),
        Key(
            "model",
            STRING,
            "the load's law: "
            + "; ".join(f"{kind.name}: {kind.doc}" for kind in LOAD_KINDS.values())
            + f"; {IMPEDANCE_LOAD}: r_ohm, l_mh/x_ohm in series. Absent: power where p_kw/q_kvar is given, "
            "else impedance",
            choices=(*LOAD_KINDS, IMPEDANCE_LOAD),
        ),
        # The law-driven kinds' keys (mgflow.kinds), then the impedance load's.
        *merged_keys(LOAD_KINDS.values()),
        Key("r_ohm", NUMBER, "impedance load: resistance per phase, wye", "ohm", sign=NONNEGATIVE),
        Key(
            "l_mh",
            NUMBER,
            "impedance load: inductance per phase, wye, in series with r_ohm",
            "mH",
            sign=NONNEGATIVE,
        ),
        Key(
            "x_ohm",
            NUMBER,
            "impedance load: reactance per phase at f*, instead of l_mh",
            "ohm",
            sign=NONNEGATIVE,
        ),
    ),
    rules=(
        "A load is either a power load (p_kw and/or q_kvar, with alpha, beta, kpf, kqf) or an "
        "impedance load (r_ohm and/or one of l_mh, x_ohm), never both; its impedance must "
        "not be zero.",
        *(rule for kind in LOAD_KINDS.values() for rule in kind.rules),
        "A model given must match the keys (power or current: p_kw/q_kvar; impedance: r_ohm/l_mh/x_ohm).",
    ),
)

SOURCES = Key(
    "sources",
    ROWS,
    "sources that are not grid-forming inverter units",
    keys=(
        Key("id", STRING, "unique id", default=REQUIRED),
        Key("bus", STRING, "bus of the source", default=REQUIRED, refers_to="bus"),
        Key(
            "kind",
            STRING,
            "slack fixes |V| and angle; pv fixes P and |V|; pq injects fixed P and Q",
            default=REQUIRED,
            choices=tuple(SOURCE_KINDS),
        ),
        Key("v_pu", NUMBER, "voltage magnitude (slack: default 1; pv: required)", "p.u.", sign=POSITIVE),
        Key("angle_deg", NUMBER, "voltage angle (slack only; default 0)", "deg"),
        Key("p_kw", NUMBER, "injected active power (pv, pq)", "kW"),
        Key("q_kvar", NUMBER, "injected reactive power (pq)", "kvar"),
        Key("q_min_kvar", NUMBER, "reactive limit (pv, reported)", "kvar"),
        Key("q_max_kvar", NUMBER, "reactive limit (pv, reported)", "kvar"),
        Key(
            "time_constant_s",
            NUMBER,
            "pq only, time-domain models: the injection is an admittance that follows P and Q "
            f"with this lag (default {POWER_LAG_S:g}, chosen by mgflow)",
            "s",
            sign=POSITIVE,
        ),
        Key(
            "p_control",
            GROUP,
            "pv only, time-domain models: the source is an ideal voltage source at v_pu whose "
            "frequency follows omega* + kp (p_kw - P) + ki * integral(p_kw - P); chosen by mgflow",
            keys=(
                Key("kp", NUMBER, "proportional gain", "rad/s per p.u. power", 1.0, NONNEGATIVE),
                Key("ki", NUMBER, "integral gain", "rad/s^2 per p.u. power", 5.0, POSITIVE),
            ),
        ),
    ),
    rules=(
        "slack takes v_pu and angle_deg; pv takes p_kw and v_pu (both required), "
        "q_min_kvar/q_max_kvar and p_control; pq takes p_kw and q_kvar (both required). Other keys are "
        "errors.",
        "Two slack or pv sources on one bus must ask for the same v_pu (and angle); a bus "
        "with a pv or slack source cannot be a voltage-restoration bus.",
    ),
)

_FILTER = Key(
    "filter",
    GROUP,
    "LC output filter (time-domain models only)",
    keys=(
        Key("r_ohm", NUMBER, "filter inductor resistance", "ohm", sign=NONNEGATIVE),
        Key("l_mh", NUMBER, "filter inductance", "mH", sign=POSITIVE),
        Key("c_uf", NUMBER, "filter capacitance", "uF", sign=POSITIVE),
    ),
)

_FEEDER = Key(
    "feeder",
    GROUP,
    "impedance from the filter capacitor node <dg id>.c to bus",
    keys=_impedance_keys("feeder"),
    rules=_IMPEDANCE_RULES,
)

_EFFICIENCY = Key(
    "efficiency",
    GROUP,
    "inverter efficiency eta = (a1 P_in + a0) / (P_in^2 + b1 P_in + b0), P_in in kW",
    keys=(
        Key("a1", NUMBER, "numerator slope", "1", REQUIRED),
        Key("a0", NUMBER, "numerator constant", "kW", REQUIRED),
        Key("b1", NUMBER, "denominator slope", "kW", REQUIRED),
        Key("b0", NUMBER, "denominator constant", "kW^2", REQUIRED),
    ),
)

_GAINS = Key(
    "gains",
    GROUP,
    "inner control loops in dq (time-domain models); defaults from thesis Table 2.5, per phase in SI units",
    keys=(
        Key("kpc", NUMBER, "current loop proportional gain", "V/A", 20.0, POSITIVE),
        Key("kic", NUMBER, "current loop integral gain", "V/(A s)", 40.0, POSITIVE),
        Key("kpv", NUMBER, "voltage loop proportional gain", "A/V", 2.4e-2, POSITIVE),
        Key("kiv", NUMBER, "voltage loop integral gain", "A/(V s)", 4.5, POSITIVE),
        Key(
            "kff",
            NUMBER,
            "feed-forward of the output current into the current reference; the thesis does not give "
            "it: 1 (full) by default, since with Pogaku's 0.75 and these gains two units on one bus "
            "swing against each other (a mode at 0.3 +- 9j 1/s in droop_12bus)",
            "1",
            1.0,
            NONNEGATIVE,
        ),
    ),
)

# The carrier of a case whose units all keep the average bridge (no converter key): the
# periodic steady state still steps on one. Not the m_f key's default: the reader fills a
# default into every converter given, where it would stand beside an f_carrier_hz.
AVERAGED_M_F = 20

_CONVERTER = Key(
    "converter",
    GROUP,
    "the unit's bridge as a three-leg two-level converter, for the periodic steady state (mgflow pss); "
    "every other model takes the bridge as its average",
    keys=(
        Key("v_dc_v", NUMBER, "DC-link voltage; each leg is at +-v_dc_v/2", "V", REQUIRED, POSITIVE),
        Key(
            "m_f",
            NUMBER,
            "carrier frequency in multiples of f* (an integer); in a droop-only island, whose frequency "
            "is an unknown, carrier periods per turn of the unit's own angle (synchronous PWM: each "
            "unit's carrier locked to its own modulating angle); at least 11 (below it SPWM's sidebands "
            "m_f - 4 and 2 m_f - 5 reach the fundamental or another carrier group's orders: refused); a case "
            f"where no unit has a converter is integrated on a carrier of m_f {AVERAGED_M_F}",
            "1",
            sign=POSITIVE,
        ),
        Key(
            "f_carrier_hz",
            NUMBER,
            "carrier frequency (an integer multiple of f*; in a droop-only island it is m_f = f_carrier_hz / f* "
            "that holds)",
            "Hz",
            sign=POSITIVE,
        ),
        Key(
            "modulation",
            STRING,
            "spwm: sine-triangle PWM, regular-sampled once per carrier period at the carrier's peak",
            default="spwm",
            choices=("spwm",),
        ),
        Key(
            "model",
            STRING,
            "switched: the legs commute; averaged: each leg makes its modulating signal (the bridge "
            "of the averaged model, in the same machinery)",
            default="switched",
            choices=("switched", "averaged"),
        ),
        Key(
            "carrier_phase_deg",
            NUMBER,
            "the carrier's phase in degrees of its period: the unit samples, and its pulses are "
            "centred, that much later than a unit at 0 (interleaved converters); in a droop-only "
            "island, later than the peak its own angle sets",
            "deg",
            0.0,
        ),
        Key(
            "steps_per_carrier",
            NUMBER,
            "integration steps per carrier period (an integer): no step is longer than 1/steps of it",
            "1",
            16.0,
            POSITIVE,
        ),
    ),
    rules=("Give m_f or f_carrier_hz, not both.",),
)

DGS = Key(
    "dgs",
    ROWS,
    "grid-forming inverter-based DG units",
    keys=(
        Key("id", STRING, "unique id", default=REQUIRED),
        Key("bus", STRING, "network bus at the end of the feeder", default=REQUIRED, refers_to="bus"),
        Key(
            "control",
            STRING,
            "droop: P-omega and Q-V droop, frequency free; hierarchical: droop plus "
            "secondary frequency and voltage restoration",
            default=REQUIRED,
            choices=tuple(UNIT_KINDS),
        ),
        Key(
            "kp",
            NUMBER,
            "P-omega droop: omega = omega* - kp (P - p_set), P the unit's three-phase power",
            "rad/s/W",
            REQUIRED,
            POSITIVE,
        ),
        Key(
            "kq",
            NUMBER,
            "Q-V droop: V = V* - kq (Q - q_set), Q three-phase, V line-to-line RMS volts",
            "V/var",
            REQUIRED,
            POSITIVE,
        ),
        Key("v_set_pu", NUMBER, "droop voltage reference V*", "p.u.", 1.0, POSITIVE),
        Key("p_set_kw", NUMBER, "droop active-power offset", "kW", 0.0),
        Key("q_set_kvar", NUMBER, "droop reactive-power offset", "kvar", 0.0),
        Key("s_max_kva", NUMBER, "capacity", "kVA", sign=POSITIVE),
        _FILTER,
        _FEEDER,
        _EFFICIENCY,
        _GAINS,
        _CONVERTER,
        Key(
            "power_filter_hz",
            NUMBER,
            "cut-off of the first-order low-pass filter on the measured P and Q (time-domain "
            "models; the thesis does not give it, 5 Hz as in Pogaku et al. 2007)",
            "Hz",
            5.0,
            POSITIVE,
        ),
    ),
    rules=(
        "The controlled voltage and the measured P, Q are those of the filter capacitor "
        "node: <dg id>.c when a feeder is given, else bus.",
    ),
)

SECONDARY = Key(
    "secondary",
    GROUP,
    "secondary frequency and voltage restoration (for control: hierarchical units)",
    keys=(
        Key(
            "frequency",
            GROUP,
            "frequency restoration: u_w = -ki (delta_m - delta_m0) in steady state",
            default=REQUIRED,
            keys=(
                Key("bus", STRING, "bus whose angle delta_m is measured", default=REQUIRED, refers_to="bus"),
                Key("kp", NUMBER, "proportional gain (time domain only)", "", 0.0, NONNEGATIVE),
                Key("ki", NUMBER, "integral gain", "1/s", REQUIRED, POSITIVE),
                Key(
                    "angle0_deg",
                    NUMBER,
                    "delta_m0; 90 when the PLL locks on the q-axis voltage (thesis cases)",
                    "deg",
                    0.0,
                ),
                Key(
                    "pll",
                    GROUP,
                    "SRF-PLL measuring the frequency at bus (time-domain models): omega_m = "
                    "omega* + kp v_q + ki * integral(v_q), v_q in p.u.; defaults chosen by mgflow "
                    "(natural frequency 10 Hz, damping 0.7)",
                    keys=(
                        Key("kp", NUMBER, "proportional gain", "rad/s per p.u.", 88.0, POSITIVE),
                        Key("ki", NUMBER, "integral gain", "rad/s^2 per p.u.", 3950.0, POSITIVE),
                    ),
                ),
            ),
        ),
        Key(
            "voltage",
            ROWS,
            "voltage-restoration controllers; each holds |V_bus| = v_ref_pu with one common u_v",
            keys=(
                Key("bus", STRING, "restored bus", default=REQUIRED, refers_to="bus"),
                Key("v_ref_pu", NUMBER, "restored voltage", "p.u.", REQUIRED, POSITIVE),
                Key("kp", NUMBER, "proportional gain (time domain only)", "", 0.0, NONNEGATIVE),
                Key(
                    "ki",
                    NUMBER,
                    "integral gain (time domain only; thesis Table 2.5's kiv)",
                    "1/s",
                    4.0,
                    NONNEGATIVE,
                ),
                Key("dgs", STRING_LIST, "hierarchical units it drives", default=REQUIRED, refers_to="dg"),
            ),
        ),
    ),
    rules=(
        "Required when a unit has control: hierarchical, an error otherwise. A unit may be "
        "driven by one voltage controller at most, a bus restored by one at most; a "
        "hierarchical unit in no controller has u_v = 0. No slack source with hierarchical "
        "units.",
    ),
)

OPF = Key(
    "opf",
    GROUP,
    "extended optimal power flow (thesis ch. 3); read by mgflow opf",
    keys=(
        Key(
            "weights",
            GROUP,
            "weights of the objective, eq. 3.8",
            keys=(
                Key("efficiency", NUMBER, "alpha: weight of sum (P_in - P_out)^2", "1/kW^2", 1.0, NONNEGATIVE),
                Key("voltage", NUMBER, "beta: weight of sum (|V| - v_ref)^2", "1/p.u.^2", 1.0, NONNEGATIVE),
            ),
        ),
        Key("pcc", STRING_LIST, "buses in F_V (eq. 3.6); absent: every bus", refers_to="bus"),
        Key("v_ref_pu", NUMBER, "voltage reference of F_V", "p.u.", 1.0, POSITIVE),
        Key(
            "bounds",
            GROUP,
            "box bounds on the decisions",
            keys=(
                Key("kp", PAIR, "bounds on kp", "rad/s/W"),
                Key("kq", PAIR, "bounds on kq", "V/var"),
                Key("v_set_pu", PAIR, "bounds on v_set_pu", "p.u."),
            ),
        ),
        Key("f_hz", PAIR, "optional frequency band", "Hz"),
        Key(
            "min_damping_per_s",
            NUMBER,
            "optional small-signal margin: every mode of the averaged time-domain model at the "
            "optimum has a real part <= -min_damping_per_s (needs the units' filters)",
            "1/s",
            sign=POSITIVE,
        ),
    ),
)

CASE = Key(
    "case",
    GROUP,
    "a case file",
    keys=(
        Key("mgflow", NUMBER, "format version; must be 1", default=REQUIRED),
        Key("name", STRING, "free text", default=""),
        BASE,
        BUSES,
        LINES,
        LOADS,
        SOURCES,
        DGS,
        SECONDARY,
        OPF,
    ),
)

# Tables that may be given as the name of a CSV file instead of a YAML list.
CSV_TABLES: Final = ("buses", "lines", "loads", "sources", "dgs")
# Tables whose rows carry an id, unique across all of them.
ID_TABLES: Final = CSV_TABLES


def table(name: str) -> Key:
    key = CASE.sub(name)
    if key is None or key.kind != ROWS:
        raise KeyError(name)
    return key


# --- Unbalanced (phase-coordinate) cases -------------------------------------------------------
# A case holding any key below that the balanced tables lack (``mgflow.case.unbalanced``
# tells) is read by these tables instead and solved in phase coordinates, as an OpenDSS script
# is; the balanced tables above read every other case exactly as before.

_PHASES_DOC = (
    "the conductors it connects, in its own order, as letters of its bus's phases (a, b, c; n the "
    "bus's neutral; s1, s2 a split-phase service's legs): e.g. a, bc, abc, abcn, s1, s1s2, s1 s2 n; "
    "absent: the bus's phases"
)
_PHASE_POWER_DOC = (
    "a number: the total over its phases, split evenly; or per phase, a mapping {a: .., b: .., c: ..} "
    "(wye) or {ab: .., bc: .., ca: ..} (delta; the units are the pairs named), {s1: .., s2: ..} or "
    "{s1s2: ..} on a split-phase service; CSV columns p_kw.a"
)

UNBALANCED_BASE = Key(
    "base",
    GROUP,
    "bases of an unbalanced case",
    default=REQUIRED,
    keys=(
        Key("f_hz", NUMBER, "nominal frequency f*: the lines', transformers' and sources' data are at it", "Hz",
            50.0, POSITIVE),
        Key("v_kv", NUMBER, "line-to-line voltage of loads, capacitors and sources that give no v_kv", "kV",
            sign=POSITIVE),
        Key("s_kva", NUMBER, "three-phase power base (reported; the phase power flow works in SI units)", "kVA",
            sign=POSITIVE),
        Key("v_bases_kv", NUMBER_LIST,
            "the voltage bases (line to line) a bus's p.u. values are on: each bus takes the one nearest its "
            "no-load voltage (OpenDSS's Set voltagebases and Calcvoltagebases); absent: its no-load voltage", "kV"),
    ),
)  # fmt: skip

UNBALANCED_BUSES = Key(
    "buses",
    ROWS,
    "buses of an unbalanced network (required, but for those its network script gives)",
    keys=(
        Key("id", STRING, "unique id among the buses", default=REQUIRED),
        Key(
            "phases",
            STRING,
            "its conductors: a subset of a b c n (n an explicit neutral, four-wire), or of s1 s2 n "
            "for a split-phase service (the legs of a centre-tapped transformer's secondary, OpenDSS's nodes 1 "
            "and 2; n its centre tap made explicit); not a b c with s1 s2",
            default="abc",
        ),
        Key(
            "ground",
            GROUP,
            "the impedance from its neutral n to earth (a grounding resistor or reactor; without it the "
            "neutral is earthed only through what the elements connect)",
            keys=(
                Key("r_ohm", NUMBER, "resistance", "ohm", 0.0, NONNEGATIVE),
                Key("x_ohm", NUMBER, "reactance at f_hz (it follows the frequency)", "ohm", 0.0, NONNEGATIVE),
            ),
        ),
    ),
)

_EARTH_KEYS = (
    Key("rg_ohm_per_km", NUMBER, "earth-return resistance Rg of Carson's law, the frequency law of R (OpenDSS's "
        "default 0.01805 ohm per kft)", "ohm/km", _RG / _KM_PER_KFT, NONNEGATIVE),
    Key("xg_ohm_per_km", NUMBER, "earth-return reactance Xg at f*, the frequency law of X (OpenDSS's default "
        "0.155081 ohm per kft)", "ohm/km", _XG / _KM_PER_KFT, NONNEGATIVE),
    Key("rho_ohm_m", NUMBER, "earth resistivity of that law", "ohm m", 100.0, POSITIVE),
)  # fmt: skip

_LINE_DATA_KEYS = (
    Key("r_matrix_ohm_per_km", NUMBER_LIST, "phase resistance matrix: its lower triangle row by row (OpenDSS's "
        "rmatrix) or all n^2 values, as a flat list or a list of rows", "ohm/km"),
    Key("x_matrix_ohm_per_km", NUMBER_LIST, "phase reactance matrix at f*, as r_matrix_ohm_per_km", "ohm/km"),
    Key("c_matrix_nf_per_km", NUMBER_LIST, "phase shunt capacitance matrix, as r_matrix_ohm_per_km; absent: 0",
        "nF/km"),
    Key("r1_ohm_per_km", NUMBER, "positive-sequence resistance", "ohm/km", sign=NONNEGATIVE),
    Key("x1_ohm_per_km", NUMBER, "positive-sequence reactance at f*", "ohm/km"),
    Key("r0_ohm_per_km", NUMBER, "zero-sequence resistance; absent: r1_ohm_per_km", "ohm/km", sign=NONNEGATIVE),
    Key("x0_ohm_per_km", NUMBER, "zero-sequence reactance at f*; absent: x1_ohm_per_km", "ohm/km"),
    Key("c1_nf_per_km", NUMBER, "positive-sequence capacitance; absent: 0", "nF/km", sign=NONNEGATIVE),
    Key("c0_nf_per_km", NUMBER, "zero-sequence capacitance; absent: c1_nf_per_km", "nF/km", sign=NONNEGATIVE),
    *_EARTH_KEYS,
)  # fmt: skip

_LINE_DATA_RULES = (
    "Give the phase matrices (r_matrix_ohm_per_km and x_matrix_ohm_per_km, c_matrix_nf_per_km optional) or the "
    "sequence data (r1_ohm_per_km and x1_ohm_per_km, the others optional), not both; the matrices' size is the "
    "conductors of the line using them.",
)

LINECODES = Key(
    "linecodes",
    ROWS,
    "line impedance data per km, referenced by lines[].linecode (OpenDSS's LineCode)",
    keys=(Key("id", STRING, "unique id among the linecodes", default=REQUIRED), *_LINE_DATA_KEYS),
    rules=_LINE_DATA_RULES,
)

WIRES = Key(
    "wires",
    ROWS,
    "conductors of line geometries (OpenDSS's WireData): what is not given is filled as OpenDSS fills it "
    "(Rac = 1.02 Rdc, GMR = 0.7788 radius)",
    keys=(
        Key("id", STRING, "unique id among the wires", default=REQUIRED),
        Key("gmr_m", NUMBER, "geometric mean radius (at power frequency)", "m", sign=POSITIVE),
        Key("radius_m", NUMBER, "radius", "m", sign=POSITIVE),
        Key("rdc_ohm_per_km", NUMBER, "DC resistance", "ohm/km", sign=POSITIVE),
        Key("rac_ohm_per_km", NUMBER, "resistance at power frequency", "ohm/km", sign=POSITIVE),
        Key("capradius_m", NUMBER, "radius for the capacitance (bundles); absent: radius_m", "m", sign=POSITIVE),
    ),
    rules=("Give gmr_m or radius_m, and rdc_ohm_per_km or rac_ohm_per_km.",),
)

LINE_GEOMETRIES = Key(
    "line_geometries",
    ROWS,
    "overhead conductor arrangements (OpenDSS's LineGeometry): a line by geometry has its impedance and "
    "capacitance computed from them at every frequency, by its earth model",
    keys=(
        Key("id", STRING, "unique id among the geometries", default=REQUIRED),
        Key("wires", STRING_LIST, "each conductor's wire, phases first", default=REQUIRED, refers_to="wire"),
        Key("x_m", NUMBER_LIST, "each conductor's horizontal position", "m", REQUIRED),
        Key("h_m", NUMBER_LIST, "each conductor's height above earth", "m", REQUIRED),
        Key("n_phases", NUMBER, "how many of the conductors are phases; absent: all", "", sign=POSITIVE),
        Key("kron_neutrals", STRING, "yes: the conductors after the phases are folded into them (OpenDSS's "
            "reduce=yes); no: each stays a conductor of the line", default="no", choices=("yes", "no")),
    ),
)  # fmt: skip

UNBALANCED_LINES = Key(
    "lines",
    ROWS,
    "lines of an unbalanced network: by a linecode, or by their own matrices or sequence data",
    keys=(
        Key("id", STRING, "unique id among the lines", default=REQUIRED),
        Key("from", STRING, "from bus", default=REQUIRED, refers_to="bus"),
        Key("to", STRING, "to bus", default=REQUIRED, refers_to="bus"),
        Key("phases", STRING, _PHASES_DOC + " (the from bus's)"),
        Key("to_phases", STRING, "the conductors at the to end, where they differ from phases"),
        Key(
            "switch",
            FLAG,
            "true: a closed switch, OpenDSS's switch=yes (its stub of 1 ohm sequence impedances "
            "over 0.001 units, 1.1 and 1 nF: no length nor impedance keys)",
            default=False,
        ),
        Key("length_km", NUMBER, "length (required but for a switch)", "km", sign=NONNEGATIVE),
        Key("linecode", STRING, "the linecodes row holding its data", refers_to="linecode"),
        Key("geometry", STRING, "the line_geometries row it is strung on", refers_to="geometry"),
        Key(
            "earth_model",
            STRING,
            "a line by geometry: the earth-return model (OpenDSS's Set EarthModel)",
            default="deri",
            choices=("deri", "carson", "fullcarson"),
        ),
        *_LINE_DATA_KEYS,
    ),
    rules=(
        "Give a linecode, a geometry (with rho_ohm_m, earth_model) or the line's own data: one of them; a switch none.",
        *_LINE_DATA_RULES,
    ),
)

_KV_DOC = "rated voltage: line to line for two and three phases, across the winding for one"
_WINDING = tuple(
    Key(
        f"w{k}",
        GROUP,
        f"winding {k}" + (" (a three-winding transformer)" if k == 3 else ""),
        default=REQUIRED if k < 3 else None,
        keys=(
            Key("bus", STRING, "bus of the winding", default=REQUIRED, refers_to="bus"),
            Key("phases", STRING, "its phase conductors, then (wye) its neutral's or (one phase) its other end's: "
                "abc a grounded wye, abcn a wye on the bus's neutral, a one phase to earth, ab one phase a to b, "
                "0b one phase from the earth to b (a split-phase secondary's second half, OpenDSS's bus.0.2); "
                "a centre-tapped secondary's halves: s1 and 0s2 (centre on the earth), s1n and ns2 (on n); "
                "absent: the bus's phases"),
            Key("conn", STRING, "wye or delta (OpenDSS's phase shift: the low-voltage side lags by 30 degrees in "
                "Dy and Yd)", default="wye", choices=("wye", "delta")),
            Key("kv", NUMBER, _KV_DOC + "; required, here or in the row's xfmrcode", "kV", sign=POSITIVE),
            Key("kva", NUMBER, "rating", "kVA", 1000.0, POSITIVE),
            Key("pct_r", NUMBER, "resistance on the rating", "%", 0.2, NONNEGATIVE),
            Key("tap_pu", NUMBER, "tap", "p.u.", 1.0, POSITIVE),
            Key("rneut_ohm", NUMBER, "wye: neutral-to-earth resistance inside the transformer (0 with xneut_ohm 0: "
                "solid); absent: none", "ohm", sign=NONNEGATIVE),
            Key("xneut_ohm", NUMBER, "wye: neutral-to-earth reactance at f*", "ohm", 0.0),
        ),
    )
    for k in (1, 2, 3)
)  # fmt: skip

TRANSFORMERS = Key(
    "transformers",
    ROWS,
    "two- and three-winding transformers, three- or single-phase (OpenDSS's Transformer)",
    keys=(
        Key("id", STRING, "unique id among the transformers", default=REQUIRED),
        Key("xfmrcode", STRING, "the xfmrcodes row giving its data: the row's own keys override the code's",
            refers_to="xfmrcode"),
        Key("n_phases", NUMBER, "phases of each winding (1, 2 or 3)", "", 3.0, POSITIVE),
        *_WINDING,
        Key("xhl_pct", NUMBER, "reactance between windings 1 and 2 on winding 1's kVA", "%", 7.0, POSITIVE),
        Key("xht_pct", NUMBER, "reactance between windings 1 and 3", "%", 35.0, POSITIVE),
        Key("xlt_pct", NUMBER, "reactance between windings 2 and 3", "%", 30.0, POSITIVE),
        Key("noloadloss_pct", NUMBER, "no-load loss on winding 1's kVA", "%", 0.0, NONNEGATIVE),
        Key("imag_pct", NUMBER, "magnetising current on winding 1's kVA", "%", 0.0, NONNEGATIVE),
        Key("ppm_antifloat", NUMBER, "OpenDSS's small shunt to earth at each winding, ppm of its base admittance",
            "ppm", 1.0, NONNEGATIVE),
        Key("lead_lag", STRING, "lag: ANSI (the low-voltage side lags); lead: the high-voltage side lags "
            "(OpenDSS's leadlag=euro)", default="lag", choices=("lag", "lead")),
    ),
    rules=("Every winding has n_phases phase letters (one more for its neutral or other end); a delta winding of "
           "three phases needs three distinct phases of its bus.",
           "With an xfmrcode, each key the row leaves out (n_phases, a winding's conn, kv, ..., xhl_pct, ...) is "
           "the code's, default or given, as OpenDSS's XfmrCode= fills a transformer before its own properties; "
           "the row gives each of the code's windings a bus (w3 for a three-winding code) and no other winding.",),
)  # fmt: skip

# OpenDSS's XfmrCode: a transformers row's data without its buses (lead_lag stays the row's, as
# OpenDSS's XfmrCode has no LeadLag).
_CODE_KEYS = ("n_phases", "xhl_pct", "xht_pct", "xlt_pct", "noloadloss_pct", "imag_pct", "ppm_antifloat")


def _code_winding(winding: Key) -> Key:
    """A transformers row's winding group as an xfmrcodes row holds it: no bus, no phases, kv required."""
    keys = tuple(
        replace(k, doc=_KV_DOC, default=REQUIRED) if k.name == "kv" else k
        for k in winding.keys
        if k.name not in ("bus", "phases")
    )
    return replace(winding, keys=keys, default=REQUIRED if winding.name != "w3" else None)


XFMRCODES = Key(
    "xfmrcodes",
    ROWS,
    "transformer data referenced by transformers[].xfmrcode (OpenDSS's XfmrCode): its windings' ratings and "
    "the reactances and losses, without buses",
    keys=(
        Key("id", STRING, "unique id among the xfmrcodes", default=REQUIRED),
        TRANSFORMERS.child("n_phases"),
        *(_code_winding(k) for k in _WINDING),
        *(TRANSFORMERS.child(name) for name in _CODE_KEYS[1:]),
    ),
    rules=("A code's windings are w1, w2 and, for a three-winding transformer, w3.",),
)

UNBALANCED_LOAD_MODELS = {
    kind.name: kind for kind in (_power_load.KIND, _current_load.KIND, _zip_load.KIND, *_OPENDSS_LOAD_KINDS.values())
}
UNBALANCED_LAW_KEYS = tuple(
    key for key in merged_keys(UNBALANCED_LOAD_MODELS.values()) if key.name not in ("p_kw", "q_kvar", "time_constant_s")
)

UNBALANCED_LOADS = Key(
    "loads",
    ROWS,
    "loads of an unbalanced network, wye or delta, per phase",
    keys=(
        Key("id", STRING, "unique id among the loads", default=REQUIRED),
        Key("bus", STRING, "bus the load is on", default=REQUIRED, refers_to="bus"),
        Key("phases", STRING, _PHASES_DOC + "; wye: n puts its neutral on the bus's (else earth)"),
        Key("conn", STRING, "wye: each unit phase to neutral; delta: phase to phase", default="wye",
            choices=("wye", "delta")),
        Key("model", STRING, "the law each unit draws, of |V| across it on its rated voltage: "
            + "; ".join(f"{kind.name}: {kind.doc}" for kind in UNBALANCED_LOAD_MODELS.values())
            + ". YAML loads (power, current, zip) keep their laws at every voltage, no band; the opendss_ models are "
            "OpenDSS's load models 1-8 with their band keys (loads converted from a .dss)",
            default=_power_load.NAME, choices=tuple(UNBALANCED_LOAD_MODELS)),
        Key("v_kv", NUMBER, "rated voltage (OpenDSS's kV): line to line, or across the unit for a one-phase wye "
            "load (a wye on both legs s1 s2: across both, each unit on half of it); absent: base.v_kv (line to "
            "line)", "kV", sign=POSITIVE),
        Key("p_kw", PHASE_NUMBER, "active power drawn at the rated voltage: " + _PHASE_POWER_DOC, "kW"),
        Key("q_kvar", PHASE_NUMBER, "reactive power drawn at the rated voltage, as p_kw", "kvar"),
        *UNBALANCED_LAW_KEYS,
    ),
)  # fmt: skip

_SHUNT_KEYS = (
    Key("id", STRING, "unique id among its table", default=REQUIRED),
    Key("bus", STRING, "bus", default=REQUIRED, refers_to="bus"),
    Key("phases", STRING, _PHASES_DOC + "; wye: n puts its neutral on the bus's (else earth)"),
    Key("conn", STRING, "wye: each unit phase to neutral; delta: phase to phase (two letters: one unit)",
        default="wye", choices=("wye", "delta")),
    Key("kvar", NUMBER, "rating, the total of its phases", "kvar", REQUIRED, POSITIVE),
    Key("v_kv", NUMBER, "rated voltage (as loads[].v_kv); absent: base.v_kv", "kV", sign=POSITIVE),
)  # fmt: skip

CAPACITORS = Key(
    "capacitors",
    ROWS,
    "capacitor banks, wye or delta (OpenDSS's Capacitor, one step)",
    keys=(
        *_SHUNT_KEYS,
        Key("r_ohm", NUMBER, "wye: series resistance of each unit (a filter bank)", "ohm", 0.0, NONNEGATIVE),
        Key("xl_ohm", NUMBER, "wye: series reactance of each unit at f*", "ohm", 0.0, NONNEGATIVE),
    ),
)

REACTORS = Key(
    "reactors",
    ROWS,
    "reactors, shunt or series (OpenDSS's Reactor by its rating or R, X)",
    keys=(
        *_SHUNT_KEYS,
        Key("to", STRING, "wye: the bus of its other end, a series reactor; absent: earth (a shunt)",
            refers_to="bus"),
        Key("r_ohm", NUMBER, "series resistance of each unit", "ohm", 0.0, NONNEGATIVE),
        Key("x_ohm", NUMBER, "reactance of each unit at f*; absent: from kvar and v_kv", "ohm", sign=POSITIVE),
        Key("rp_ohm", NUMBER, "resistance in parallel with each unit", "ohm", sign=POSITIVE),
    ),
)  # fmt: skip

UNBALANCED_SOURCES = Key(
    "sources",
    ROWS,
    "the slack source (a Thevenin equivalent, OpenDSS's Vsource) and grid-feeding units",
    keys=(
        Key("id", STRING, "unique id among the sources", default=REQUIRED),
        Key("bus", STRING, "bus", default=REQUIRED, refers_to="bus"),
        Key("phases", STRING, _PHASES_DOC),
        Key("kind", STRING, "slack: EMFs behind the sequence impedances; pq: a grid-feeding unit injecting P, Q",
            default=REQUIRED, choices=("slack", "pq")),
        Key("v_kv", NUMBER, "rated voltage, line to line (one phase: across it; a pq wye on both legs s1 s2: across "
            "both, each unit on half of it); absent: base.v_kv", "kV",
            sign=POSITIVE),
        Key("v_pu", NUMBER, "slack: EMF on v_kv", "p.u.", sign=POSITIVE),
        Key("angle_deg", NUMBER, "slack: angle of phase a's EMF", "deg"),
        Key("mvasc3_mva", NUMBER, "slack: three-phase short-circuit power (the form used where no Isc or Z is "
            "given; OpenDSS's default 2000)", "MVA", sign=POSITIVE),
        Key("mvasc1_mva", NUMBER, "slack: single-phase short-circuit power (default 2100)", "MVA", sign=POSITIVE),
        Key("x1_r1", NUMBER, "slack: X1/R1 of the short-circuit forms (default 4)", "", sign=POSITIVE),
        Key("x0_r0", NUMBER, "slack: X0/R0 of the short-circuit forms (default 3)", "", sign=POSITIVE),
        Key("isc3_a", NUMBER, "slack: three-phase short-circuit current, instead of mvasc3_mva", "A", sign=POSITIVE),
        Key("isc1_a", NUMBER, "slack: single-phase short-circuit current, instead of mvasc1_mva", "A",
            sign=POSITIVE),
        Key("r1_ohm", NUMBER, "slack: positive-sequence resistance (the Z form: wins over the others)", "ohm"),
        Key("x1_ohm", NUMBER, "slack: positive-sequence reactance at f*", "ohm"),
        Key("r0_ohm", NUMBER, "slack: zero-sequence resistance; absent: r1_ohm", "ohm"),
        Key("x0_ohm", NUMBER, "slack: zero-sequence reactance at f*; absent: x1_ohm", "ohm"),
        Key("r2_ohm", NUMBER, "slack: negative-sequence resistance; absent: r1_ohm", "ohm"),
        Key("x2_ohm", NUMBER, "slack: negative-sequence reactance at f*; absent: x1_ohm", "ohm"),
        Key("conn", STRING, "pq: wye or delta", default="wye", choices=("wye", "delta")),
        Key("p_kw", PHASE_NUMBER, "pq: active power injected: " + _PHASE_POWER_DOC, "kW"),
        Key("q_kvar", PHASE_NUMBER, "pq: reactive power injected, as p_kw", "kvar"),
        Key("model", STRING, "pq: constant: P and Q at every voltage; opendss_generator: OpenDSS's Generator "
            "model 1, the admittance of its power below vminpu and above vmaxpu", default="constant",
            choices=("constant", "opendss_generator")),
        Key("vminpu", NUMBER, "pq, opendss_generator: lower edge of its band (default 0.90)", "p.u.",
            sign=POSITIVE),
        Key("vmaxpu", NUMBER, "pq, opendss_generator: upper edge of its band (default 1.10)", "p.u.",
            sign=POSITIVE),
    ),
    rules=("At least one slack source (several are several Vsources, as OpenDSS allows). The impedance form "
           "of a slack is Z (r1_ohm/x1_ohm given), else Isc "
           "(isc3_a or isc1_a given), else MVAsc, as OpenDSS resolves them.",),
)  # fmt: skip

REGULATORS = Key(
    "regulators",
    ROWS,
    "step-voltage regulators' controls on transformers (OpenDSS's RegControl, its static control loop)",
    keys=(
        Key("id", STRING, "unique id among the regulators", default=REQUIRED),
        Key("transformer", STRING, "the transformer it taps", default=REQUIRED, refers_to="transformer"),
        Key("winding", NUMBER, "the winding it watches (1-based)", "", 1.0, POSITIVE),
        Key("tap_winding", NUMBER, "the winding it taps; absent: winding", "", sign=POSITIVE),
        Key("vreg_v", NUMBER, "the voltage it holds on the PT's secondary", "V", 120.0, POSITIVE),
        Key("band_v", NUMBER, "its band, centred on vreg_v", "V", 3.0, POSITIVE),
        Key("pt_ratio", NUMBER, "PT ratio", "", 60.0, POSITIVE),
        Key("ct_primary_a", NUMBER, "CT primary rating (the compensator's current base)", "A", 300.0, POSITIVE),
        Key("ldc_r_ohm", NUMBER, "line-drop compensator R, volts per CT-secondary ampere", "ohm", 0.0),
        Key("ldc_x_ohm", NUMBER, "line-drop compensator X", "ohm", 0.0),
        Key("delay_s", NUMBER, "delay: regulators act in its order", "s", 15.0, NONNEGATIVE),
        Key("max_tap_change", NUMBER, "taps per control iteration at most", "", 16.0, POSITIVE),
        Key("pt_phase", STRING, "the winding's phase it watches (1-based), or max / min of them", default="1",
            choices=("1", "2", "3", "max", "min")),
        Key("tap_step_pu", NUMBER, "one tap step", "p.u.", 0.00625, POSITIVE),
        Key("min_tap_pu", NUMBER, "lowest tap", "p.u.", 0.9, POSITIVE),
        Key("max_tap_pu", NUMBER, "highest tap", "p.u.", 1.1, POSITIVE),
    ),
)  # fmt: skip

_UNIT_KEYS = ("id", "bus", "control", "kp", "kq", "v_set_pu", "p_set_kw", "q_set_kvar", "s_max_kva", "filter", "feeder",
              "gains", "power_filter_hz")  # fmt: skip
UNBALANCED_DGS = Key(
    "dgs",
    ROWS,
    "grid-forming units of an unbalanced network (an island's, or beside its slack): each acts by its control's "
    "laws on its total three-phase P and on the positive-sequence |V| of its bus, and presents to the negative "
    "sequence the closed-loop impedance of its inner loops (mgflow.kinds.sequence_impedance), to the zero "
    "sequence none (a three-leg bridge)",
    keys=(
        *(DGS.child(name) for name in _UNIT_KEYS),
        Key("phases", STRING, "its three phase conductors, letters of its bus's a b c in the order a, b, c of its "
            "own (a three-leg bridge: no neutral)", default="abc"),
        Key("v_kv", NUMBER, "rated line-to-line voltage: the base of v_set_pu and of kq; absent: base.v_kv", "kV",
            sign=POSITIVE),
    ),
    rules=("Its filter is required: the negative-sequence impedance is its loops' with it.",),
)  # fmt: skip

UNBALANCED_CASE = Key(
    "case",
    GROUP,
    "an unbalanced case file",
    keys=(
        Key("mgflow", NUMBER, "format version; must be 1", default=REQUIRED),
        Key("name", STRING, "free text", default=""),
        Key(
            "network",
            STRING,
            "an OpenDSS script (its path relative to this file) whose circuit, up to its first "
            "Solve, is the case's network: the tables add to it, their buses may be its",
        ),
        Key(
            "disable",
            STRING_LIST,
            "elements of the network script taken out, named as OpenDSS names them "
            "(Vsource.source, Transformer.tr1, Load.l1, RegControl.reg1)",
        ),
        UNBALANCED_BASE,
        UNBALANCED_BUSES,
        LINECODES,
        WIRES,
        LINE_GEOMETRIES,
        UNBALANCED_LINES,
        XFMRCODES,
        TRANSFORMERS,
        UNBALANCED_LOADS,
        CAPACITORS,
        REACTORS,
        UNBALANCED_SOURCES,
        REGULATORS,
        UNBALANCED_DGS,
        SECONDARY,
    ),
)
# Tables of an unbalanced case that may be CSV files.
UNBALANCED_CSV_TABLES: Final = (
    "buses", "lines", "xfmrcodes", "transformers", "loads", "capacitors", "reactors", "sources"
)  # fmt: skip
