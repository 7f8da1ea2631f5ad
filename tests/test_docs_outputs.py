"""Each output pasted in README.md and docs/*.md (a ```text block after the shell blocks of
its commands) is what those commands print today, run in order: its lines appear in their
output in order (a `...` line stands for any lines left out), each number equal to the
printed one at the digits shown (wall-clock times aside). A stale paste fails here."""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import ROOT
from hypothesis import given
from hypothesis import strategies as st
from test_docs import PAGES, _line_number, _parse_line, _parts, _run_mgflow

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


def _pastes() -> Iterator[Paste]:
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
                        line = _parse_line(str(page), raw)
                        lines.append(line.command)
                        if line.tested_as is None:  # a slow one is run only as its variant: not its output
                            commands += [p for p in _parts(line.command) if p.startswith("mgflow ")]
            elif kind == "text" and lines:
                where = f"{page.relative_to(ROOT)}:{_line_number(text, fence.start(2))}"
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


PASTES = list(_pastes())


def test_the_pastes_are_found() -> None:
    """The pages paste outputs: a change of their layout must not leave this test empty."""
    assert len(PASTES) >= 15 and all(p.commands for p in PASTES), [p.where for p in PASTES if not p.commands]


@pytest.mark.parametrize("paste", PASTES, ids=lambda p: p.where)
def test_each_pasted_output_is_what_its_commands_print(paste: Paste, tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "cases").symlink_to(ROOT / "cases")
    monkeypatch.chdir(tmp_path)
    printed, miss = "", None
    for command in paste.commands:  # in order, until what they printed holds the paste
        printed += f"$ {command}\n{_run_mgflow(command, tmp_path)[1]}"
        miss = unmatched(paste.shown, printed.splitlines())
        if miss is None:
            return
    pytest.fail(f"{paste.where}: not printed by {paste.lines}: {miss!r}\n{_indented(printed)}")


def _indented(output: str) -> str:
    return "".join(f"  | {line}\n" for line in output.splitlines()[:120])


# ---- the comparison itself ----------------------------------------------------------------
@given(value=st.floats(-1e6, 1e6, allow_nan=False), digits=st.integers(0, 8))
def test_a_number_matches_itself_at_its_digits_and_not_two_units_off(value: float, digits: int) -> None:
    shown = f"{value:.{digits}f}"
    assert number_matches(shown, repr(value))
    assert not number_matches(shown, f"{float(shown) + 2 * 10.0**-digits:.{digits}f}")


@given(value=st.floats(1e-300, 1e300), digits=st.integers(0, 6))
def test_an_exponent_form_matches_at_its_digits_and_not_three_units_off(value: float, digits: int) -> None:
    shown = f"{value:.{digits}e}"
    assert number_matches(shown, repr(value))
    assert not number_matches(shown, repr(value * (1 + 3 * 10.0**-digits)))


def test_a_stale_line_is_found_and_an_elision_is_not() -> None:
    printed = ["mgflow solve: x", "frequency  50.000000 Hz", "bus  |V| p.u.", "---  -------", "B3   1.050000"]
    assert unmatched(["frequency 50.000000 Hz", "...", "B3     1.050000"], printed) is None
    assert unmatched(["---------  ----"], printed) is None
    assert unmatched(["frequency 50.000001 Hz"], printed) == "frequency 50.000001 Hz"
    assert unmatched(["B3 1.050000", "frequency 50.000000 Hz"], printed) == "frequency 50.000000 Hz"  # order
    assert unmatched(["B4 1.050000"], printed) == "B4 1.050000"
    assert line_matches("status optimal (29 iterations, 130.5 ms)", "status optimal (29 iterations, 98.1 ms)")
    assert not line_matches("status optimal (29 iterations, 130.5 ms)", "status optimal (30 iterations, 130.5 ms)")
    assert line_matches("30 s simulated in 51576 steps, 2.68 s; x", "30 s simulated in 51576 steps, 3.1 s; x")
    assert not line_matches("30 s simulated in 51576 steps, 2.68 s", "20 s simulated in 51576 steps, 2.68 s")
