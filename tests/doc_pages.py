"""The documentation's pages and their command lines, and how the tests run a documented
mgflow command (in-process, as a user's shell would)."""

from __future__ import annotations

import re
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path

from click.testing import CliRunner
from conftest import ROOT

from mgflow.cli import main

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@dataclass(frozen=True)
class Line:
    """One command line of a fenced block: where it is, what it runs, what it documents."""

    where: str
    command: str
    exit_code: int
    tested_as: str | None


def line_number(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def parse_line(where: str, raw: str) -> Line:
    """A command and its trailing comment: `# exit N` is the documented exit code (0 when
    absent), `tested as: CMD` the cheaper variant the test runs in place of a slow one."""
    commented = re.match(r"(.*?)\s+#\s(.*)$", raw)
    command, comment = commented.groups() if commented else (raw, "")
    code = re.search(r"\bexit (\d+)\b", comment)
    variant = re.search(r"tested as: (mgflow [^;#]*)", comment)
    return Line(
        where, command.strip(), int(code.group(1)) if code else 0, variant.group(1).strip() if variant else None
    )


def parts(command: str) -> list[str]:
    return [part.strip() for part in command.split("&&")]


def run_mgflow(part: str, cwd: Path) -> tuple[int, str]:
    """One mgflow command in-process (CliRunner); a pipe goes through the shell."""
    if " | " in part:
        done = subprocess.run(part, shell=True, cwd=cwd, capture_output=True, text=True, check=False)
        return done.returncode, done.stdout + done.stderr
    words = shlex.split(part)
    target = None
    if len(words) >= 2 and words[-2] == ">":
        words, target = words[:-2], cwd / words[-1]
    assert words[0] == "mgflow"
    result = CliRunner().invoke(main, words[1:], catch_exceptions=True)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception  # an unexpected exception is a bug, whatever the exit code
    if target is not None:
        target.write_text(result.stdout)
    return result.exit_code, result.output
