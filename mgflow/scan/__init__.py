"""Frequency-domain scans of a case: impedances, resonances, switching bands."""
