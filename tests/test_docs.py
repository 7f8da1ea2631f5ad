"""The documentation is kept true: the format reference is derived from the schema, every
shell and Python block of README.md and docs/*.md runs as written with its documented exit
code, every command has a page naming each of its options, and every link resolves inside
the repository."""

from __future__ import annotations

import re
import shlex
from importlib.metadata import metadata

import pytest
from conftest import ROOT
from doc_pages import PAGES, Line, line_number, parse_line, parts, run_mgflow
from doc_pastes import PASTES, Paste, indented, unmatched

from mgflow.case import schema
from mgflow.case.docs import reference
from mgflow.cli import main

SHELL_FENCE = re.compile(r"^```(sh|console)\n(.*?)^```", re.S | re.M)
WORKFLOW_FENCE = re.compile(r"^```yaml\n(# \.github/workflows/.*?)^```", re.S | re.M)
PYTHON_FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
# The studies block is run by its own test below, which also checks the figures it quotes.
STUDIES_BLOCK = "import mgflow\nfrom mgflow.dynamics.events"


def _shell_blocks() -> list[list[Line]]:
    """The command lines of every shell block (and of the CI workflow's `run:` steps), a
    block's lines together: they run in order in one directory, as when pasted."""
    blocks = []
    for page in PAGES:
        text = page.read_text()
        for block in SHELL_FENCE.finditer(text):
            start = line_number(text, block.start(2))
            body = block.group(2).replace("\\\n", " ")  # continuation lines
            lines = []
            for k, raw in enumerate(body.splitlines()):
                if block.group(1) == "console":
                    if not raw.startswith("$ "):
                        continue  # the output shown after a command
                    raw = raw[2:]
                if raw.strip() and not raw.lstrip().startswith("#"):
                    lines.append(parse_line(f"{page.relative_to(ROOT)}:{start + k}", raw))
            blocks.append(lines)
        for block in WORKFLOW_FENCE.finditer(text):
            start = line_number(text, block.start(1))
            runs = [(k, re.match(r"\s*- run: (.*)", raw)) for k, raw in enumerate(block.group(1).splitlines())]
            blocks.append([parse_line(f"{page.relative_to(ROOT)}:{start + k}", m.group(1)) for k, m in runs if m])
    return blocks


def _distinct(blocks: list[list[Line]]) -> list[list[Line]]:
    """A block shown on several pages (the front page repeats the pages' examples) runs once."""
    seen: dict[tuple[tuple[str, int, str | None], ...], list[Line]] = {}
    for block in blocks:
        key = tuple((ln.command, ln.exit_code, ln.tested_as) for ln in block)
        if any("mgflow " in ln.command for ln in block):
            seen.setdefault(key, block)
    return list(seen.values())


SHELL_BLOCKS = _shell_blocks()
SHELL_LINES = [line for block in SHELL_BLOCKS for line in block]
EXTRAS = set(metadata("mgflow").get_all("Provides-Extra") or [])
CI_RUN = (ROOT / ".ci" / "run").read_text().splitlines()


DOC_BLOCKS = _distinct(SHELL_BLOCKS)


def _output_commands(block: list[Line]) -> list[str]:
    """The mgflow commands of a block whose output a paste may show (a slow one runs only as
    its cheaper variant, whose output is not the documented one)."""
    return [p for line in block if line.tested_as is None for p in parts(line.command) if p.startswith("mgflow ")]


def pastes_of(block: list[Line]) -> list[Paste]:
    """The pastes this block's run is checked against: those whose first command is its own
    (a paste shows what the commands above it print, from the first until it is found)."""
    own = set(_output_commands(block))
    return [paste for paste in PASTES if paste.commands and paste.commands[0] in own]


@pytest.mark.parametrize("block", DOC_BLOCKS, ids=lambda block: block[0].where)
def test_every_documented_mgflow_command_runs_with_its_exit_code(block, tmp_path, monkeypatch):
    """Run in a fresh directory holding the repository's cases/, as a user in a clone does:
    a block's lines in order, the parts of an && chain stopping at the first failure; then
    each paste of its output (``doc_pastes``) is found in what the lines printed."""
    (tmp_path / "cases").symlink_to(ROOT / "cases")
    monkeypatch.chdir(tmp_path)
    printed = ""
    for line in block:
        command = line.tested_as or line.command
        if line.tested_as:
            assert shlex.split(line.command)[:2] == shlex.split(line.tested_as)[:2], f"{line.where}: another command"
        code, output = 0, ""
        for part in parts(command):
            if not part.startswith("mgflow "):
                continue  # pip and the test suite: test_every_install_command_installs_this_checkout
            code, output = run_mgflow(part, tmp_path)
            if line.tested_as is None:
                printed += f"$ {part}\n{output}"
            if code != 0:
                break
        assert code == line.exit_code, f"{line.where}: {command}\nexit {code}, documented {line.exit_code}\n{output}"
    own = set(_output_commands(block))
    for paste in pastes_of(block):
        shown = printed
        miss = unmatched(paste.shown, shown.splitlines())
        # A paste may show what the next blocks above it print too: those run after this one.
        for command in (c for c in paste.commands if c not in own):
            if miss is None:
                break
            shown += f"$ {command}\n{run_mgflow(command, tmp_path)[1]}"
            miss = unmatched(paste.shown, shown.splitlines())
        assert miss is None, f"{paste.where}: not printed by {paste.lines}: {miss!r}\n{indented(shown)}"


def test_every_shell_line_is_a_command_the_docs_test_knows():
    """Nothing in a shell block escapes the test: each part is run (mgflow), checked
    (pip install, the test suite) or a benchmark script said not to be run."""
    for line in SHELL_LINES:
        for part in parts(line.command):
            if part.startswith("mgflow "):
                continue
            if part.startswith("pip install ") or part == "python -m pytest":
                continue
            script = re.fullmatch(r"python (benchmarks/\w+\.py)", part)
            assert script, f"{line.where}: {part!r} is neither run nor checked by the docs test"
            assert (ROOT / script.group(1)).is_file(), f"{line.where}: {script.group(1)} does not exist"


def test_every_install_command_installs_this_checkout():
    """mgflow is not on a package index: every pip line installs the checked-out repository,
    with extras that exist, and the front page's two commands are what .ci/run runs."""
    for line in SHELL_LINES:
        for part in parts(line.command):
            if not part.startswith("pip install"):
                continue
            target = shlex.split(part)[-1]
            match = re.fullmatch(r"\.(?:\[(\w+)\])?", target)
            assert match, f"{line.where}: {part!r} does not install this checkout"
            assert match.group(1) is None or match.group(1) in EXTRAS, f"{line.where}: no extra {match.group(1)}"
    front = (ROOT / "README.md").read_text()
    two = front.split("## Two commands for a fresh machine", 1)[1].split("\n## ", 1)[0]
    commands = [block.group(2).strip() for block in SHELL_FENCE.finditer(two)]
    assert len(commands) == 2
    for command in commands:
        assert command in CI_RUN, f".ci/run does not run the front page's {command!r}"


@pytest.mark.parametrize("name", sorted(main.commands))
def test_every_command_has_a_page_with_each_option_and_its_help_example(name):
    page = ROOT / "docs" / f"{name}.md"
    text = page.read_text()
    assert f"(docs/{name}.md)" in (ROOT / "README.md").read_text(), f"the front page does not link {page.name}"
    for param in main.commands[name].params:
        for option in param.opts:
            if option.startswith("--"):
                assert re.search(re.escape(option) + r"(?![\w-])", text), f"{page.name} does not document {option}"
    help_text = " ".join((main.commands[name].help or "").split())
    example = re.search(r"Example: (mgflow .*)$", help_text)
    assert example, f"mgflow {name} --help gives no example"
    run_here = [ln.command for ln in SHELL_LINES if ln.where.startswith(f"docs/{name}.md:")]
    assert example.group(1) in run_here, f"the --help example is not run from {page.name}: {example.group(1)}"


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_every_link_resolves_inside_the_repository():
    for page in PAGES:
        text = page.read_text()
        assert "case-format.md" not in text, page
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            assert not re.match(r"[a-z]+:", target), f"{page.name} points outside the repository: {target}"
            path, _, anchor = target.partition("#")
            linked = (page.parent / path).resolve() if path else page
            assert linked.is_file(), f"{page.name}: {target} does not exist"
            assert linked.is_relative_to(ROOT), f"{page.name}: {target} is outside the repository"
            if anchor:
                headings = re.findall(r"^#+ (.*)$", linked.read_text(), re.M)
                assert anchor in {_slug(h) for h in headings}, f"{page.name}: no heading #{anchor} in {path}"


def test_the_front_page_is_a_front_page():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 210


def test_committed_reference_equals_the_generated_one():
    committed = (ROOT / "docs" / "case-reference.md").read_text()
    assert committed == reference(), "run: python -m mgflow.case.docs > docs/case-reference.md"


def test_every_schema_key_is_documented():
    text = reference()

    def walk(key, path):
        for sub in key.keys:
            name = f"{path}{sub.name}"
            assert f"`{name}`" in text, name
            walk(sub, f"{name}[]." if sub.kind == schema.ROWS else f"{name}.")

    for top in schema.CASE.keys:
        walk(top, "")


def test_the_example_case_solves_as_described():
    import yaml

    import mgflow

    text = (ROOT / "docs" / "cases.md").read_text()
    block = re.search(r"```yaml\n(mgflow: 1\n.*?)```", text, re.S)
    assert block, "the example case of docs/cases.md"
    case = mgflow.Case.from_dict(yaml.safe_load(block.group(1)))
    result = mgflow.solve(case)
    assert result.frequency_hz == 50.0  # hierarchical: restored
    assert abs(result.buses["PCC1"]["v_pu"] - 1.0) < 1e-8  # the voltage-restoration bus
    # complete for the time domain too: its simulated steady state is that power flow
    from mgflow.dynamics.validate import validate

    assert validate(case, t_max_s=60.0).passed


PYTHON_BLOCKS = [
    (f"{page.relative_to(ROOT)}:{line_number(page.read_text(), block.start(1))}", block.group(1))
    for page in PAGES
    for block in PYTHON_FENCE.finditer(page.read_text())
]


@pytest.mark.parametrize(
    "where, code", [pytest.param(*b, id=b[0]) for b in PYTHON_BLOCKS if not b[1].startswith(STUDIES_BLOCK)]
)
def test_every_python_block_runs_as_written(where, code, monkeypatch):
    monkeypatch.chdir(ROOT)
    exec(compile(code, where, "exec"), {})


def test_the_python_api_of_the_studies_runs_as_written(monkeypatch):
    blocks = [code for _, code in PYTHON_BLOCKS if code.startswith(STUDIES_BLOCK)]
    assert len(blocks) == 1, "the Python API of the studies (docs/python-api.md)"
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(blocks[0], "docs/python-api.md", "exec"), namespace)
    assert namespace["best"].status == "optimal"
    assert abs(namespace["study"].limit.lambda_max - 9.193) < 1e-3  # the figure the page quotes
    assert abs(namespace["day"].summary["efficiency_gain_pct"] - 3.82) < 5e-3


def test_the_droop_magnitudes_quoted_are_the_shipped_cases():
    """docs/cases.md's kp and kq rows: the relative frequency drop kp S_max / omega* and
    voltage drop kq S_max / V_base at full load, recomputed from the cases it names."""
    import mgflow

    rows = {
        m.group(1): m.group(0)
        for m in re.finditer(r"^\| `(kp|kq)` \|.*$", (ROOT / "docs" / "cases.md").read_text(), re.M)
    }
    units = [
        (case, dg)
        for name in ("lab_3dg.yaml", "hierarchical_12bus.yaml")
        for case in [mgflow.load_case(ROOT / "cases" / name)]
        for dg in case.dgs
    ]
    kp = [dg["kp"] * dg["s_max_kva"] * 1e3 / case.omega_nom_rad_s for case, dg in units]
    kq = [dg["kq"] * dg["s_max_kva"] * 1e3 / (case.base["v_kv"] * 1e3) * 100 for case, dg in units]
    assert all(f"{x:.1e}".replace("e-0", "e-") in rows["kp"] for x in (min(kp), max(kp)))
    assert f"{min(kq):.1f} %" in rows["kq"] and f"{max(kq):.0f} %" in rows["kq"]
