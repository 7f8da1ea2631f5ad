"""OpenDSS scripts: mgflow's own reader of ``.dss`` files (no OpenDSS needed).

``read_dss(path)`` runs a script as OpenDSS would up to its first Solve and returns a
``DssCircuit``: every object (``DssObject``: class, name, properties under OpenDSS's canonical
names with parsed values, where it was defined), the base frequency, voltage bases, earth model
and the notes of the commands kept out of the circuit. Errors are ``DssError`` (a CaseError).
"""

from mgflow.dss.model import BusSpec, DssCircuit, DssObject, Note, ShapeFile, Where
from mgflow.dss.reader import DssError, read_dss

__all__ = ["BusSpec", "DssCircuit", "DssError", "DssObject", "Note", "ShapeFile", "Where", "read_dss"]
