"""The case format: schema, reader, validation, MATPOWER import."""

from mgflow.case.model import Case
from mgflow.case.reader import load_case

__all__ = ["Case", "load_case"]
