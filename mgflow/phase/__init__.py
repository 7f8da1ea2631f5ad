"""Phase-coordinate element models: each kind's parameters and its primitive admittance matrix.

Every ``*_yprim`` function returns the element's Yprim in siemens (complex numpy), its rows and
columns in OpenDSS's terminal-conductor order: terminal 1's conductors, then terminal 2's. Where
Yprim depends on frequency, ``*_yprim_dfreq`` returns d Yprim / d f (S/Hz) at the same point.
The models follow OpenDSS's documented conventions (and its constants, where a bit-level match
with it needs them), so that a feeder read from a ``.dss`` file gives OpenDSS's network.

Kinds (module: parameters -> function):
- lines: ``LineMatrices`` (phase R, X per km, C in nF per km, length, ``EarthReturn``) ->
  ``line_yprim``; ``LineSequence`` -> ``sequence_line_matrices``; ``switch_line_matrices``;
  ``kron_line_matrices`` (a linecode's kron=yes); ``matrix_from_lower_triangle``;
- geometry: ``WireData``, ``ConcentricNeutral``, ``LineGeometry`` (positions in m, ``EarthModel``)
  -> ``geometry_line_yprim``;
- transformer: ``Winding``, ``Transformer`` -> ``transformer_yprim``;
- shunts: ``Capacitor``, ``Reactor``, ``ReactorMatrix`` -> ``capacitor_yprim``, ``reactor_yprim``,
  ``reactor_matrix_yprim``;
- vsource: ``Vsource`` -> ``vsource_yprim``, ``vsource_emf``;
- load: ``LoadImpedance`` -> ``load_yprim`` (power flow), ``load_yprim_harmonic``;
- transforms: ``fortescue``, ``vuf``, ``kron_reduce``, ``symmetric_from_sequence``, ...
Nothing here imports more than numpy.
"""

from __future__ import annotations

from mgflow.phase.geometry import (
    ConcentricNeutral,
    EarthModel,
    LineGeometry,
    WireData,
    geometry_line_yprim,
    geometry_line_yprim_dfreq,
    geometry_z_yc_per_m,
)
from mgflow.phase.lines import (
    EarthReturn,
    LineMatrices,
    LineSequence,
    kron_line_matrices,
    line_yprim,
    line_yprim_dfreq,
    matrix_from_lower_triangle,
    sequence_line_matrices,
    switch_line_matrices,
)
from mgflow.phase.load import (
    LoadConnection,
    LoadImpedance,
    load_yprim,
    load_yprim_dfreq,
    load_yprim_harmonic,
    load_yprim_harmonic_dfreq,
)
from mgflow.phase.shunts import (
    Capacitor,
    Reactor,
    ReactorMatrix,
    ShuntConnection,
    capacitor_yprim,
    capacitor_yprim_dfreq,
    reactor_matrix_yprim,
    reactor_matrix_yprim_dfreq,
    reactor_yprim,
    reactor_yprim_dfreq,
)
from mgflow.phase.transformer import (
    Transformer,
    Winding,
    WindingConnection,
    transformer_yprim,
    transformer_yprim_dfreq,
)
from mgflow.phase.transforms import (
    delta_stamp,
    fortescue,
    inverse_fortescue,
    kron_reduce,
    kron_reduce_dfreq,
    opendss_matrix_from_sequence,
    sequence_impedances,
    symmetric_from_sequence,
    two_terminal_series,
    vuf,
)
from mgflow.phase.vsource import (
    Vsource,
    sequence_impedances_ohm,
    vsource_emf,
    vsource_impedance_matrix,
    vsource_yprim,
    vsource_yprim_dfreq,
)

__all__ = [
    "Capacitor",
    "ConcentricNeutral",
    "EarthModel",
    "EarthReturn",
    "LineGeometry",
    "LineMatrices",
    "LineSequence",
    "LoadConnection",
    "LoadImpedance",
    "Reactor",
    "ReactorMatrix",
    "ShuntConnection",
    "Transformer",
    "Vsource",
    "Winding",
    "WindingConnection",
    "WireData",
    "capacitor_yprim",
    "capacitor_yprim_dfreq",
    "delta_stamp",
    "fortescue",
    "geometry_line_yprim",
    "geometry_line_yprim_dfreq",
    "geometry_z_yc_per_m",
    "inverse_fortescue",
    "kron_line_matrices",
    "kron_reduce",
    "kron_reduce_dfreq",
    "line_yprim",
    "line_yprim_dfreq",
    "load_yprim",
    "load_yprim_dfreq",
    "load_yprim_harmonic",
    "load_yprim_harmonic_dfreq",
    "matrix_from_lower_triangle",
    "opendss_matrix_from_sequence",
    "reactor_matrix_yprim",
    "reactor_matrix_yprim_dfreq",
    "reactor_yprim",
    "reactor_yprim_dfreq",
    "sequence_impedances",
    "sequence_impedances_ohm",
    "sequence_line_matrices",
    "switch_line_matrices",
    "symmetric_from_sequence",
    "transformer_yprim",
    "transformer_yprim_dfreq",
    "two_terminal_series",
    "vsource_emf",
    "vsource_impedance_matrix",
    "vsource_yprim",
    "vsource_yprim_dfreq",
    "vuf",
]
