"""The periodic steady state's result: the orbit, its Floquet multipliers, its harmonics."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mgflow import devices
from mgflow.converters import Bridges
from mgflow.dynamics.model import Model
from mgflow.dynamics.stability import floquet_rate_per_s, verdict
from mgflow.network import FloatArray
from mgflow.periodic.spectrum import constant_amplitudes, linear_amplitudes, thd_pct
from mgflow.results import FileContent, KeyedTable, ResultMethods, columns_csv, to_json

TOP_HARMONICS = 5


@dataclass(frozen=True)
class Orbit:
    """One period from the orbit's start: the time of each step end (from 0), the model's
    outputs there, and each step's bridge voltages (alpha, beta per switched unit; one
    column fewer than the times)."""

    t_s: FloatArray
    outputs: FloatArray
    bridge: FloatArray
    period_s: float


@dataclass(frozen=True)
class OrbitTables:
    harmonics: KeyedTable  # per node: thd_pct, h1_pu, amplitudes by order
    units: KeyedTable  # per unit: p_kw, q_kvar, modulation_index


def harmonic_orders(m_f: int) -> np.ndarray:
    """Orders 1 to 2 m_f + 5: the carrier's first two sideband groups."""
    return np.arange(1, 2 * m_f + 6)


def orbit_tables(model: Model, bridges: Bridges, orbit: Orbit) -> OrbitTables:
    net = model.net
    t = orbit.t_s
    index = model.output_index
    orders = harmonic_orders(bridges.m_f)
    rows = [index[f"{node}.v_d"] for node in net.node_ids]
    amplitudes = list(np.abs(linear_amplitudes(t, orbit.outputs[rows], orbit.period_s, orders)))
    harmonics = KeyedTable(
        {
            "id": list(net.node_ids),
            "thd_pct": [thd_pct(a) for a in amplitudes],
            "h1_pu": [float(a[0]) for a in amplitudes],
            "amplitudes_pu": amplitudes,
        }
    )
    s_kva = net.s_base_va / 1e3
    p_mean = [_mean(t, orbit.outputs[index[f"{i}.p_pu"]]) * s_kva for i in net.units.ids]
    q_mean = [_mean(t, orbit.outputs[index[f"{i}.q_pu"]]) * s_kva for i in net.units.ids]
    modulation = []
    sw = 0
    for u in range(len(net.units.ids)):
        if not bridges.switched[u]:
            modulation.append(float("nan"))
            continue
        # The fundamental of the bridge voltage per v_dc / 2: what the legs made.
        h1 = constant_amplitudes(t, orbit.bridge[2 * sw], orbit.period_s, np.array([1]))
        modulation.append(float(np.abs(h1[0]) / bridges.half_dc_pu[u]))
        sw += 1
    units = KeyedTable({"id": list(net.units.ids), "p_kw": p_mean, "q_kvar": q_mean, "modulation_index": modulation})
    return OrbitTables(harmonics, units)


def _mean(t: FloatArray, y: FloatArray) -> float:
    return float(np.trapezoid(y, t) / (t[-1] - t[0]))


@dataclass(frozen=True)
class PssResult(ResultMethods):
    case_name: str
    init: str
    converged: bool
    mismatch_history: tuple[float, ...]
    krylov_iterations: tuple[int, ...]
    products: int  # products Phi v taken (Newton and Floquet)
    period_s: float
    m_f: int  # carrier periods per period: the switched units' carrier, or the integration's grid
    n_states: int
    steps_per_period: int
    x0: FloatArray
    state_names: tuple[str, ...]
    multipliers: np.ndarray  # largest modulus first
    floquet_residual: float  # the largest |Phi y - mu y| / |y| of their eigenvectors
    orbit: Orbit
    waveforms: Mapping[str, FloatArray]  # waveform_columns of the orbit
    harmonics: KeyedTable
    units: KeyedTable
    timings_s: Mapping[str, float] = field(default_factory=dict)
    method: str = "newton-krylov"
    cycles: float = 0.0  # periods of the state integrated (half periods count half)
    mismatch_times_s: tuple[float, ...] = ()  # since the method's start, at each mismatch
    # where a dense method's multipliers come from: the mismatch of the iterate its Phi was
    # formed at (0: at the orbit); None for newton-krylov and the methods without Phi
    phi_mismatch_pu: float | None = None
    switched: bool = True  # some unit's legs commute; else the bridges are averaged and nothing has a carrier

    @property
    def carrier_m_f(self) -> int | None:
        """The switched units' carrier ratio; None where nothing switches."""
        return self.m_f if self.switched else None

    @property
    def iterations(self) -> int:
        return len(self.mismatch_history) - 1

    @property
    def max_abs_multiplier(self) -> float | None:
        """None where the method forms no Phi (fd, bf)."""
        return float(np.max(np.abs(self.multipliers))) if len(self.multipliers) else None

    @property
    def floquet_rate_per_s(self) -> float | None:
        """ln(max |mu|) / T, the growth rate of the least damped disturbance (None: no Phi)."""
        top = self.max_abs_multiplier
        return None if top is None else floquet_rate_per_s(top, self.period_s)

    @property
    def status(self) -> str:
        """stable, marginal or unstable by the Floquet rate (``mgflow.dynamics.stability``,
        the margin ``modes`` applies to its real parts), or not assessed."""
        rate = self.floquet_rate_per_s
        return "not assessed" if rate is None else verdict(rate)

    @property
    def stable(self) -> bool | None:
        """None where no multipliers were formed; True only outside the marginal band."""
        return None if self.status == "not assessed" else self.status == "stable"

    def tables(self) -> Mapping[str, KeyedTable]:
        return {"harmonics": self.harmonics, "units": self.units}

    def to_dict(self) -> dict[str, Any]:
        orders = harmonic_orders(self.m_f)
        harmonics = {}
        for row in self.harmonics:
            a = row["amplitudes_pu"]
            top = np.argsort(-a[1:])[:TOP_HARMONICS] + 1
            harmonics[row["id"]] = {
                "thd_pct": row["thd_pct"],
                "h1_pu": row["h1_pu"],
                "top": [[int(orders[k]), float(a[k])] for k in top],
            }
        return {
            "case": self.case_name,
            "status": self.status,
            "converged": self.converged,
            "iterations": self.iterations,
            "mismatch_history": list(self.mismatch_history),
            "krylov_iterations": list(self.krylov_iterations),
            "period_s": self.period_s,
            "m_f": self.carrier_m_f,
            "switched": self.switched,
            "n_states": self.n_states,
            "steps_per_period": self.steps_per_period,
            "init": self.init,
            "method": self.method,
            "cycles": self.cycles,
            "timings_s": dict(self.timings_s),
            "floquet": {
                "max_abs": self.max_abs_multiplier,
                "stable": self.stable,
                "rate_per_s": self.floquet_rate_per_s,
                "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
                "residual": self.floquet_residual,
                "phi_at_mismatch_pu": self.phi_mismatch_pu,
            },
            "harmonics": harmonics,
            "units": {row["id"]: {k: row[k] for k in ("p_kw", "q_kvar", "modulation_index")} for row in self.units},
        }

    def files(self, full_waveforms: bool = False) -> Mapping[str, FileContent]:
        """pss.json; waveforms.csv, decimated (``decimated_waveforms``) unless
        ``full_waveforms``; spectrum.csv."""
        waves = self.waveforms
        if not full_waveforms:
            waves = decimated_waveforms(waves, waveform_samples_per_period(self.m_f))
        return {
            "pss.json": to_json(self.to_dict()),
            "waveforms.csv": columns_csv(waves),
            "spectrum.csv": columns_csv(spectrum_columns(self)),
        }


WAVEFORM_PERIODS = 3
# waveforms.csv by default: this many samples a carrier period (at least WAVEFORM_SAMPLES_MIN a
# period), enough for every order the spectrum reports (2 m_f + 5 < 5 m_f, the Nyquist order);
# pss_9dg's every step end made a 37 MB file.
WAVEFORM_SAMPLES_PER_CARRIER = 10
WAVEFORM_SAMPLES_MIN = 200


def waveform_columns(model: Model, orbit: Orbit) -> dict[str, FloatArray]:
    """time_s, every node's phase voltages and every unit's output currents (p.u. of the
    phase peak) at every step end over WAVEFORM_PERIODS periods of the orbit, which
    repeats to the Newton tolerance."""
    index = model.output_index
    steps = len(orbit.t_s) - 1
    times = np.concatenate([orbit.t_s[:steps] + k * orbit.period_s for k in range(WAVEFORM_PERIODS)])
    columns: dict[str, FloatArray] = {"time_s": np.append(times, WAVEFORM_PERIODS * orbit.period_s)}
    pairs = [(f"{node}.v", f"{node}.v_d", f"{node}.v_q") for node in model.net.node_ids]
    pairs += [(f"{unit}.i", f"{unit}.i_o_d", f"{unit}.i_o_q") for unit in model.net.units.ids]
    for prefix, re_name, im_name in pairs:
        # The phases of an alpha-beta vector are the bridge's modulation law at unit scale.
        abc = devices.phase_modulation(orbit.outputs[index[re_name]], orbit.outputs[index[im_name]], 1.0)
        for phase, values in zip("abc", abc, strict=True):
            one = np.asarray(values, dtype=float)
            columns[f"{prefix}{phase}_pu"] = np.append(np.tile(one[:steps], WAVEFORM_PERIODS), one[-1])
    return columns


def waveform_samples_per_period(m_f: int | None) -> int:
    """The decimated waveforms' samples a period: WAVEFORM_SAMPLES_PER_CARRIER a carrier
    period, at least WAVEFORM_SAMPLES_MIN."""
    return max(WAVEFORM_SAMPLES_MIN, WAVEFORM_SAMPLES_PER_CARRIER * (m_f or 0))


def decimated_waveforms(columns: Mapping[str, FloatArray], samples_per_period: int) -> dict[str, FloatArray]:
    """The rows of ``waveform_columns`` at ``samples_per_period`` step ends a period, evenly
    spread over the steps (every step where a period has fewer), the same in each period,
    and the last row: a subset of the full rows, never an interpolation."""
    rows = len(columns["time_s"])
    steps = (rows - 1) // WAVEFORM_PERIODS
    picked = np.unique(np.round(np.linspace(0, steps, min(steps, samples_per_period), endpoint=False)).astype(int))
    every = np.append(np.concatenate([picked + k * steps for k in range(WAVEFORM_PERIODS)]), rows - 1)
    return {name: np.asarray(values)[every] for name, values in columns.items()}


def spectrum_columns(result: PssResult) -> dict[str, Any]:
    """Per node, the amplitude of each harmonic order of its phase-a voltage."""
    columns: dict[str, Any] = {"order": harmonic_orders(result.m_f)}
    for row in result.harmonics:
        columns[f"{row['id']}.va_pu"] = row["amplitudes_pu"]
    return columns
