"""The registry of element kinds (the line models, the shunt and the impedance load live here too)."""
