"""The outputs pasted in README.md and docs/*.md (a ```text block after the shell blocks of
its commands) and how one is found in what its commands print: its lines in order (a `...`
line stands for any lines left out), each number equal to the printed one at the digits
shown (wall-clock times aside). test_docs checks each paste against the run of its block."""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass

from conftest import ROOT
from doc_pages import PAGES, line_number, parse_line, parts

FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?![\w.])")
RULE = re.compile(r"^[-\s]+$")  # a table's rule: its width follows the columns
# Wall-clock readings depend on the machine, not on the case: a measured time in ms with
# decimals ("130.5 ms)") or in s with decimals after a comma (", 2.68 s;", ", 0.565 s wall").
WALL_TIME = re.compile(r"\d+\.\d+(?= ms\b)|(?<=, )\d+\.\d+(?= s\b)")


@dataclass(frozen=True)
class Paste:
    where: str
    shown: list[str]
    commands: list[str]  # the mgflow commands before it, in the order a user runs them
    lines: list[str]  # the documented command lines (for the message)


def pastes() -> Iterator[Paste]:
    """Each ```text block preceded by shell blocks since the last one: the commands it may show."""
    for page in PAGES:
        text = page.read_text()
        commands: list[str] = []
        lines: list[str] = []
        for fence in FENCE.finditer(text):
            kind, body = fence.group(1), fence.group(2)
            if kind == "sh":
                for raw in body.replace("\\\n", " ").splitlines():
                    if raw.strip() and not raw.lstrip().startswith("#"):
                        line = parse_line(str(page), raw)
                        lines.append(line.command)
                        if line.tested_as is None:  # a slow one is run only as its variant: not its output
                            commands += [p for p in parts(line.command) if p.startswith("mgflow ")]
            elif kind == "text" and lines:
                where = f"{page.relative_to(ROOT)}:{line_number(text, fence.start(2))}"
                yield Paste(where, body.splitlines(), list(commands), list(lines))
                commands, lines = [], []


def _shape(line: str) -> str:
    """A line without its numbers and with its runs of blanks as one."""
    return " ".join(NUMBER.sub("#", WALL_TIME.sub("T", line)).split())


def number_matches(shown: str, printed: str) -> bool:
    """Whether the printed number, rounded to the digits ``shown`` has, is the shown one."""
    value = float(printed)
    if not math.isfinite(value):
        return shown == printed
    if "e" in shown.lower():
        mantissa, exponent = shown.lower().split("e")
        digits = len(mantissa.partition(".")[2])
        return f"{value:.{digits}e}" == f"{float(mantissa):.{digits}f}e{int(exponent):+03d}"
    digits = len(shown.partition(".")[2])
    return f"{value:.{digits}f}" == f"{float(shown):.{digits}f}"


def line_matches(shown: str, printed: str) -> bool:
    if RULE.match(shown) and shown.strip():
        return bool(RULE.match(printed)) and bool(printed.strip())
    if _shape(shown) != _shape(printed):
        return False
    numbers = [NUMBER.findall(WALL_TIME.sub("T", line)) for line in (shown, printed)]
    return all(number_matches(s, p) for s, p in zip(*numbers, strict=True))


def unmatched(shown: list[str], printed: list[str]) -> str | None:
    """The first shown line not found, in order, among the printed lines (None: all found)."""
    at = 0
    for line in shown:
        if line.strip() in ("", "..."):
            continue
        while at < len(printed) and not line_matches(line, printed[at]):
            at += 1
        if at == len(printed):
            return line
        at += 1
    return None


PASTES = list(pastes())


def indented(output: str) -> str:
    return "".join(f"  | {line}\n" for line in output.splitlines()[:120])


PASTES = list(pastes())
