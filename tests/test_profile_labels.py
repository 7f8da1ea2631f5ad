"""Profile and scenario files: a comment is a whole line starting with '#' before the
header; after it every non-blank line is a step, whatever its label starts with, so no
data row is ever dropped (a comment line there is refused as a row of the wrong width)."""

from __future__ import annotations

import csv
import io
import json

import pytest
from click.testing import CliRunner
from conftest import CASES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.cli import main
from mgflow.errors import CaseError
from mgflow.studies.profile import read_profile

LAB = CASES / "lab_3dg.yaml"
HEADER = ["hour", "V2.p_kw", "V2.q_kvar"]

# one record a line: no control characters and nothing str.splitlines breaks a line at
LABEL_CHARS = st.characters(blacklist_categories=("Cc", "Cs", "Zl", "Zp"))
LABELS = st.text(LABEL_CHARS, min_size=1, max_size=12).filter(lambda s: s == s.strip())
HASHED = st.builds(lambda tail: "#" + tail, st.text(LABEL_CHARS, max_size=8).filter(lambda s: s == s.rstrip()))


def _csv_text(comments: list[str], labels: list[str]) -> str:
    buffer = io.StringIO()
    buffer.writelines(f"#{c}\n" for c in comments)
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(HEADER)
    for k, label in enumerate(labels):
        writer.writerow([label, 1.0 + 0.1 * k, 0.5])
    return buffer.getvalue()


@pytest.fixture(scope="module")
def lab() -> mgflow.Case:
    return mgflow.load_case(LAB)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    comments=st.lists(st.text(LABEL_CHARS, max_size=20), max_size=3),
    labels=st.lists(LABELS | HASHED, min_size=1, max_size=6, unique=True),
)
def test_every_data_row_is_a_step_whatever_its_label(tmp_path_factory, lab, comments, labels):
    """Truth: the labels and loads as written by Python's csv writer (which quotes a
    label only where CSV needs it); the comments before the header are skipped."""
    path = tmp_path_factory.mktemp("profile") / "p.csv"
    path.write_text(_csv_text(comments, labels), encoding="utf-8")
    steps = read_profile(path, lab)
    assert [s.label for s in steps] == labels
    assert [dict(((e, k), v) for e, k, v in s.values)[("V2", "p_kw")] for s in steps] == pytest.approx(
        [1.0 + 0.1 * k for k in range(len(labels))]
    )


@pytest.mark.parametrize("line", ["# a comment after the header", "#", "#note"])
def test_a_comment_line_after_the_header_is_refused_naming_it(tmp_path, lab, line):
    path = tmp_path / "p.csv"
    path.write_text(f"# where the numbers come from\nhour,V2.p_kw,V2.q_kvar\n0,1.5,0.8\n{line}\n1,1.6,0.8\n")
    with pytest.raises(CaseError, match=r"line 4 has 1 cells, the header 3 \(a comment line goes before the header\)"):
        read_profile(path, lab)


def test_a_batch_solves_the_row_labelled_with_a_hash(tmp_path):
    """The issue's example: a scenario '#2' was dropped, exit 0. Now it is solved and in
    --out, and the batch counts three scenarios."""
    scenarios = tmp_path / "s.csv"
    scenarios.write_text("# loads of PCC2\nhour,V2.p_kw\n1,1.5\n#2,1.6\n3,1.7\n")
    out = tmp_path / "out.csv"
    run = CliRunner().invoke(main, ["batch", str(LAB), "--scenarios", str(scenarios), "--out", str(out), "--json"])
    assert run.exit_code == 0, run.output
    with out.open(newline="") as handle:
        solved = [row["scenario"] for row in csv.DictReader(handle)]
    assert sorted(solved) == ["#2", "1", "3"]
    again = CliRunner().invoke(
        main, ["batch", str(LAB), "--scenarios", str(scenarios), "--out", str(out), "--resume", "--json"]
    )
    assert again.exit_code == 0, again.output
    summary = json.loads(again.stdout)
    assert (summary["scenarios"], summary["solved_now"], summary["already_done"]) == (3, 0, 3)


def test_an_opf_profile_keeps_the_hash_labelled_step(tmp_path, lab):
    path = tmp_path / "p.csv"
    path.write_text('hour,V2.p_kw\n"#1",1.5\n#2,1.6\n')
    assert [s.label for s in read_profile(path, lab)] == ["#1", "#2"]
