"""OpenDSS itself (through dss-python), the second implementation the reader is checked against.

OpenDSS on Linux matches file names exactly, while the published feeders were written on Windows
(``Redirect IEEELinecodes.DSS`` beside ``IEEELineCodes.DSS``): ``windows_copy`` copies a feeder's
folder and adds a link under each spelling its scripts use, so that OpenDSS reads the same files.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest
from feeders import FEEDERS

dss = pytest.importorskip("dss")

# Every entry script the reader is checked on: the feeders (feeders.py) and the others.
ENTRY_SCRIPTS = (*FEEDERS, "34Bus/Run_IEEE34Mod1.dss", "8500-Node/Master.dss", "8500-Node/Master-unbal.dss")

_NAMED_FILE = re.compile(
    r"(?:^\s*(?:redirect|compile|buscoords)\s+|file\s*=\s*)([^\s)!]+)", re.IGNORECASE | re.MULTILINE
)
_SOLVE = re.compile(r"^\s*solve\b", re.IGNORECASE)


def windows_copy(folder: Path, into: Path) -> Path:
    target = into / folder.name
    shutil.copytree(folder, target)
    for script in list(target.rglob("*")):
        if not script.is_file() or script.stat().st_size > 2_000_000:
            continue
        text = script.read_text(encoding="latin-1")
        for written in _NAMED_FILE.findall(text):
            rel = written.replace("\\", "/")
            wanted = script.parent / rel
            if wanted.exists():
                continue
            parent = wanted.parent
            for candidate in parent.iterdir() if parent.is_dir() else ():
                if candidate.name.lower() == wanted.name.lower():
                    wanted.symlink_to(candidate.name)
                    break
    return target


def engine():
    """A fresh OpenDSS engine of its own (a new context: other tests' engines do not touch it)."""
    DSS = dss.DSS.NewContext()
    DSS.AllowChangeDir = True
    DSS.Text.Command = "clear"
    DSS.Text.Command = "set DefaultBaseFrequency=60"  # it outlives a clear
    return DSS


def run_until_solve(DSS, script: Path) -> None:
    """OpenDSS runs the script's lines up to its first Solve, from the script's folder."""
    cwd = os.getcwd()  # OpenDSS's cd, Compile and Redirect move the process's: put it back
    try:
        DSS.Text.Command = f'cd "{script.parent}"'
        in_block = False
        for line in script.read_text(encoding="latin-1").splitlines():
            if not in_block and line.startswith("/*"):
                in_block = True
            if in_block:
                in_block = "*/" not in line
                continue
            if _SOLVE.match(line):
                return
            if line.strip():
                DSS.Text.Command = line
    finally:
        os.chdir(cwd)


def run_text(DSS, text: str, folder: Path) -> None:
    script = folder / "opendss_run.dss"
    script.write_text(text)
    run_until_solve(DSS, script)
