"""The OpenDSS classes the reader knows: each one's properties in OpenDSS's order (the order
positional values and abbreviations follow), the kind of value each holds, and the defaults an
element model needs where the script leaves a property unset.

The names and their order are OpenDSS's (as its current release lists them). A name's prefix
resolves as OpenDSS resolves it: the exact name first, else the first name in this order that
begins with it. Kinds:
real, int, str, bool, bus, units (a length unit), conn (wye or delta), reals, strs, buses,
conns, matrix (square symmetric, OpenDSS's lower triangle or full form).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

Value = object  # a parsed value: see DssObject.props


@dataclass(frozen=True)
class Indexed:
    """Properties held once per winding (Transformer, XfmrCode) or per conductor (LineGeometry):
    a count property sizes them, an index property selects the one the singular names set, and
    each plural name sets them all."""

    count: str
    index: str
    defaults: Mapping[str, Value]
    plurals: Mapping[str, str]


@dataclass(frozen=True)
class DssClass:
    name: str
    props: tuple[str, ...]
    kinds: Mapping[str, str]
    defaults: Mapping[str, Value] = field(default_factory=dict)
    synonyms: Mapping[str, str] = field(default_factory=dict)  # e.g. Transformer X12 -> XHL
    indexed: Indexed | None = None
    is_element: bool = True  # a circuit element (Enabled, Disable apply); else a library object

    def resolve(self, name: str) -> str | None:
        """The canonical property a name or prefix means (OpenDSS: exact, else first prefix)."""
        low = name.lower()
        lows = [p.lower() for p in self.props]
        if low in lows:
            return self.props[lows.index(low)]
        for p, lp in zip(self.props, lows, strict=True):
            if lp.startswith(low):
                return p
        return None


def _cls(
    name: str,
    spec: str,
    defaults: Mapping[str, Value] | None = None,
    *,
    synonyms: Mapping[str, str] | None = None,
    indexed: Indexed | None = None,
    is_element: bool = True,
) -> DssClass:
    props: list[str] = []
    kinds: dict[str, str] = {}
    for item in spec.split():
        prop, _, kind = item.partition(":")
        props.append(prop)
        kinds[prop] = kind or "str"
    return DssClass(
        name,
        tuple(props),
        MappingProxyType(kinds),
        MappingProxyType(dict(defaults or {})),
        MappingProxyType(dict(synonyms or {})),
        indexed,
        is_element,
    )


_PD_TAIL = "NormAmps:real EmergAmps:real FaultRate:real pctPerm:real Repair:real BaseFreq:real Enabled:bool Like"
_PC_TAIL = "Spectrum BaseFreq:real Enabled:bool Like"
_CTRL_TAIL = "BaseFreq:real Enabled:bool Like"
_WIRE_TAIL = (
    "RDC:real RAC:real RUnits:units GMRAC:real GMRUnits:units Radius:real RadUnits:units NormAmps:real "
    "EmergAmps:real Diam:real Seasons:int Ratings:reals CapRadius:real Like"
)

_WINDING = {"Conn": "wye", "kV": 12.47, "kVA": 1000.0, "Tap": 1.0, "%R": 0.2, "RNeut": -1.0, "XNeut": 0.0}
_WINDING_PLURALS = {"Conns": "Conn", "kVs": "kV", "kVAs": "kVA", "Taps": "Tap", "%Rs": "%R"}
_XFMR_COMMON = {
    "Phases": 3,
    "Windings": 2,
    "XHL": 7.0,
    "XHT": 35.0,
    "XLT": 30.0,
    "%NoLoadLoss": 0.0,
    "%IMag": 0.0,
    "ppm_Antifloat": 1.0,
    "MaxTap": 1.1,
    "MinTap": 0.9,
    "NumTaps": 32,
}
# OpenDSS's default line impedances: ohms and nF per unit length
_SEQUENCE = {"R1": 0.058, "X1": 0.1206, "R0": 0.1784, "X0": 0.4047, "C1": 3.4, "C0": 1.6}
_XFMR_SYNONYMS = {"X12": "XHL", "X13": "XHT", "X23": "XLT"}

CLASSES: Mapping[str, DssClass] = MappingProxyType(
    {
        c.name.lower(): c
        for c in (
            _cls(
                "Vsource",
                "Bus1:bus BasekV:real pu:real Angle:real Frequency:real Phases:int MVASC3:real MVASC1:real "
                "X1R1:real X0R0:real Isc3:real Isc1:real R1:real X1:real R0:real X0:real ScanType Sequence "
                "Bus2:bus Z1:reals Z0:reals Z2:reals puZ1:reals puZ0:reals puZ2:reals BaseMVA:real Yearly "
                "Daily Duty Model puZIdeal:reals " + _PC_TAIL,
                {"BasekV": 115.0, "pu": 1.0, "Angle": 0.0, "Phases": 3, "MVASC3": 2000.0, "MVASC1": 2100.0},
            ),
            _cls(
                "Line",
                "Bus1:bus Bus2:bus LineCode Length:real Phases:int R1:real X1:real R0:real X0:real C1:real "
                "C0:real RMatrix:matrix XMatrix:matrix CMatrix:matrix Switch:bool Rg:real Xg:real rho:real "
                "Geometry Units:units Spacing Wires:strs EarthModel CNCables:strs TSCables:strs B1:real "
                "B0:real Seasons:int Ratings:reals LineType " + _PD_TAIL,
                {"Length": 1.0, "Phases": 3, "Units": "none", "Switch": False, **_SEQUENCE},
            ),
            _cls(
                "LineCode",
                "NPhases:int R1:real X1:real R0:real X0:real C1:real C0:real Units:units RMatrix:matrix "
                "XMatrix:matrix CMatrix:matrix BaseFreq:real NormAmps:real EmergAmps:real FaultRate:real "
                "PctPerm:real Repair:real Kron:bool Rg:real Xg:real rho:real Neutral:int B1:real B0:real "
                "Seasons:int Ratings:reals LineType Like",
                {"NPhases": 3, "Units": "none", **_SEQUENCE},
                is_element=False,
            ),
            _cls(
                "LineGeometry",
                "NConds:int NPhases:int Cond:int Wire X:real H:real Units:units NormAmps:real EmergAmps:real "
                "Reduce:bool Spacing Wires:strs CNCable CNCables:strs TSCable TSCables:strs Seasons:int "
                "Ratings:reals LineType Like",
                {"NConds": 3, "NPhases": 3, "Reduce": False},
                indexed=Indexed(
                    "NConds",
                    "Cond",
                    MappingProxyType({"Wire": "", "X": 0.0, "H": 0.0, "Units": "none", "CNCable": "", "TSCable": ""}),
                    MappingProxyType({"Wires": "Wire", "CNCables": "CNCable", "TSCables": "TSCable"}),
                ),
                is_element=False,
            ),
            _cls("LineSpacing", "NConds:int NPhases:int X:reals H:reals Units:units Like", is_element=False),
            _cls("WireData", _WIRE_TAIL, is_element=False),
            _cls(
                "CNData",
                "k:int DiaStrand:real GMRStrand:real RStrand:real EpsR:real InsLayer:real DiaIns:real "
                "DiaCable:real " + _WIRE_TAIL,
                is_element=False,
            ),
            _cls(
                "TSData",
                "DiaShield:real TapeLayer:real TapeLap:real EpsR:real InsLayer:real DiaIns:real DiaCable:real "
                + _WIRE_TAIL,
                is_element=False,
            ),
            _cls(
                "Load",
                "Phases:int Bus1:bus kV:real kW:real PF:real Model:int Yearly Daily Duty Growth Conn:conn "
                "kvar:real RNeut:real XNeut:real Status Class:int VMinpu:real VMaxpu:real VMinNorm:real "
                "VMinEmerg:real XfkVA:real AllocationFactor:real kVA:real %Mean:real %StdDev:real "
                "CVRWatts:real CVRVars:real kWh:real kWhDays:real CFactor:real CVRCurve NumCust:int "
                "ZIPV:reals %SeriesRL:real RelWeight:real VLowpu:real puXHarm:real XRHarm:real " + _PC_TAIL,
                {
                    "Phases": 3,
                    "kV": 12.47,
                    "kW": 10.0,
                    "PF": 0.88,
                    "Model": 1,
                    "Conn": "wye",
                    "VMinpu": 0.95,
                    "VMaxpu": 1.05,
                    "VLowpu": 0.5,
                },
            ),
            _cls(
                "Capacitor",
                "Bus1:bus Bus2:bus Phases:int kvar:reals kV:real Conn:conn CMatrix:matrix Cuf:reals R:reals "
                "XL:reals Harm:reals NumSteps:int States:reals " + _PD_TAIL,
                {"Phases": 3, "kvar": (1200.0,), "kV": 12.47, "Conn": "wye", "NumSteps": 1},
            ),
            _cls(
                "Reactor",
                "Bus1:bus Bus2:bus Phases:int kvar:real kV:real Conn:conn RMatrix:matrix XMatrix:matrix "
                "Parallel:bool R:real X:real Rp:real Z1:reals Z2:reals Z0:reals Z:reals RCurve LCurve "
                "LmH:real " + _PD_TAIL,
                {"Phases": 3, "kvar": 100.0, "kV": 12.47, "Conn": "wye", "Parallel": False},
            ),
            _cls(
                "Transformer",
                "Phases:int Windings:int Wdg:int Bus:bus Conn:conn kV:real kVA:real Tap:real %R:real "
                "RNeut:real XNeut:real Buses:buses Conns:conns kVs:reals kVAs:reals Taps:reals XHL:real "
                "XHT:real XLT:real XSCArray:reals Thermal:real n:real m:real FLRise:real HSRise:real "
                "%LoadLoss:real %NoLoadLoss:real NormHkVA:real EmergHkVA:real Sub:bool MaxTap:real "
                "MinTap:real NumTaps:int SubName %IMag:real ppm_Antifloat:real %Rs:reals Bank XfmrCode "
                "XRConst:bool X12:real X13:real X23:real LeadLag WdgCurrents Core RDCOhms:reals "
                "Seasons:int Ratings:reals " + _PD_TAIL,
                _XFMR_COMMON,
                synonyms=_XFMR_SYNONYMS,
                indexed=Indexed(
                    "Windings",
                    "Wdg",
                    MappingProxyType({"Bus": None, **_WINDING}),
                    MappingProxyType({"Buses": "Bus", **_WINDING_PLURALS}),
                ),
            ),
            _cls(
                "XfmrCode",
                "Phases:int Windings:int Wdg:int Conn:conn kV:real kVA:real Tap:real %R:real RNeut:real "
                "XNeut:real Conns:conns kVs:reals kVAs:reals Taps:reals XHL:real XHT:real XLT:real "
                "XSCArray:reals Thermal:real n:real m:real FLRise:real HSRise:real %LoadLoss:real "
                "%NoLoadLoss:real NormHkVA:real EmergHkVA:real MaxTap:real MinTap:real NumTaps:int "
                "%IMag:real ppm_Antifloat:real %Rs:reals X12:real X13:real X23:real RDCOhms:reals "
                "Seasons:int Ratings:reals Like",
                _XFMR_COMMON,
                synonyms=_XFMR_SYNONYMS,
                indexed=Indexed(
                    "Windings", "Wdg", MappingProxyType(dict(_WINDING)), MappingProxyType(_WINDING_PLURALS)
                ),
                is_element=False,
            ),
            _cls(
                "RegControl",
                "Transformer Winding:int VReg:real Band:real PTRatio:real CTPrim:real R:real X:real Bus "
                "Delay:real Reversible:bool RevVReg:real RevBand:real RevR:real RevX:real TapDelay:real "
                "DebugTrace:bool MaxTapChange:int InverseTime:bool TapWinding:int VLimit:real PTPhase "
                "RevThreshold:real RevDelay:real RevNeutral:bool EventLog:bool RemotePTRatio:real TapNum:int "
                "Reset:bool LDC_Z:real Rev_Z:real Cogen:bool " + _CTRL_TAIL,
                {
                    "Winding": 1,
                    "VReg": 120.0,
                    "Band": 3.0,
                    "PTRatio": 60.0,
                    "CTPrim": 300.0,
                    "R": 0.0,
                    "X": 0.0,
                    "Delay": 15.0,
                    "TapDelay": 2.0,
                    "MaxTapChange": 16,
                },
            ),
            _cls(
                "CapControl",
                "Element Terminal:int Capacitor Type PTRatio:real CTRatio:real OnSetting:real OffSetting:real "
                "Delay:real VoltOverride:bool VMax:real VMin:real DelayOff:real DeadTime:real CTPhase PTPhase "
                "VBus EventLog:bool UserModel UserData pctMinkvar:real Reset:bool ControlSignal " + _CTRL_TAIL,
                {"Terminal": 1, "PTRatio": 60.0, "CTRatio": 60.0, "OnSetting": 300.0, "OffSetting": 200.0},
            ),
            _cls(
                "Generator",
                "Phases:int Bus1:bus kV:real kW:real PF:real kvar:real Model:int VMinpu:real VMaxpu:real "
                "Yearly Daily Duty DispMode DispValue:real Conn:conn Status Class:int Vpu:real Maxkvar:real "
                "Minkvar:real PVFactor:real ForceOn:bool kVA:real MVA:real Xd:real Xdp:real Xdpp:real H:real "
                "D:real UserModel UserData ShaftModel ShaftData DutyStart:real DebugTrace:bool Balanced:bool "
                "XRdp:real UseFuel:bool FuelkWh:real %Fuel:real %Reserve:real Refuel:bool DynamicEq DynOut " + _PC_TAIL,
                {"Phases": 3, "kV": 12.47, "kW": 1000.0, "PF": 0.88, "Model": 1, "Conn": "wye"},
            ),
            _cls(
                "PVSystem",
                "Phases:int Bus1:bus kV:real Irradiance:real Pmpp:real %Pmpp:real Temperature:real PF:real "
                "Conn:conn kvar:real kVA:real %CutIn:real %CutOut:real EffCurve P-TCurve %R:real %X:real "
                "Model:int VMinpu:real VMaxpu:real Balanced:bool LimitCurrent:bool Yearly Daily Duty TYearly "
                "TDaily TDuty Class:int UserModel UserData DebugTrace:bool VarFollowInverter:bool "
                "DutyStart:real WattPriority:bool PFPriority:bool %PMinNoVars:real %PMinkvarMax:real "
                "kvarMax:real kvarMaxAbs:real kVDC:real Kp:real PITol:real SafeVoltage:real SafeMode:bool "
                "DynamicEq DynOut ControlMode AmpLimit:real AmpLimitGain:real " + _PC_TAIL,
                {"Phases": 3, "kV": 12.47, "Irradiance": 1.0, "Pmpp": 500.0, "PF": 1.0, "kVA": 500.0, "Conn": "wye"},
            ),
            _cls(
                "LoadShape",
                "NPts:int Interval:real Mult:reals Hour:reals Mean:real StdDev:real CSVFile SngFile DblFile "
                "Action QMult:reals UseActual:bool PMax:real QMax:real SInterval:real MInterval:real PBase:real "
                "QBase:real PMult:reals PQCSVFile MemoryMapping:bool Interpolation Like",
                is_element=False,
            ),
            # Meters read and kept; they measure and do not change the network.
            _cls(
                "EnergyMeter",
                "Element Terminal:int Action Option:strs kVANormal:real kVAEmerg:real PeakCurrent:reals "
                "ZoneList:strs LocalOnly:bool Mask:reals Losses:bool LineLosses:bool XfmrLosses:bool "
                "SeqLosses:bool 3PhaseLosses:bool VBaseLosses:bool PhaseVoltageReport:bool Int_Rate:real "
                "Int_Duration:real SAIFI:real SAIFIkW:real SAIDI:real CAIDI:real CustInterrupts:real " + _CTRL_TAIL,
            ),
            _cls(
                "Monitor",
                "Element Terminal:int Mode:int Action Residual:bool VIPolar:bool PPolar:bool " + _CTRL_TAIL,
            ),
        )
    }
)


def find_class(name: str) -> DssClass | None:
    """A class by its name, matched whole and case-insensitively (OpenDSS does not abbreviate
    class names)."""
    return CLASSES.get(name.lower())
