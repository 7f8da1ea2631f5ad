"""Each output pasted in README.md and docs/*.md is checked against what its commands print
(test_docs runs each documented block once and checks the pastes that follow it); here, that
every paste has a block that runs its commands, and the comparison itself."""

from __future__ import annotations

from doc_pastes import PASTES, line_matches, number_matches, unmatched
from hypothesis import given
from hypothesis import strategies as st
from test_docs import DOC_BLOCKS, pastes_of


def test_the_pastes_are_found() -> None:
    """The pages paste outputs: a change of their layout must not leave this test empty."""
    assert len(PASTES) >= 15 and all(p.commands for p in PASTES), [p.where for p in PASTES if not p.commands]


def test_every_paste_is_checked_by_the_run_of_one_documented_block() -> None:
    """A paste whose commands no single block runs would be checked by nobody."""
    checked = {paste.where for block in DOC_BLOCKS for paste in pastes_of(block)}
    assert [p.where for p in PASTES if p.where not in checked] == []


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
