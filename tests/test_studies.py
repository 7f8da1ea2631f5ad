"""Load sweeps, the loadability limit and batches."""

from __future__ import annotations

import csv
import itertools
import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import CASES, local_cluster, make_case

import mgflow
from mgflow.cli import main
from mgflow.studies.batch import run_batch
from mgflow.studies.continuation import loadability
from mgflow.studies.profile import read_profile
from mgflow.studies.sweep import LoadScaling, sweep

H12 = CASES / "hierarchical_12bus.yaml"


def cli(*args):
    """The mgflow command line with these arguments (paths allowed)."""
    return CliRunner().invoke(main, [str(a) for a in args])


def _read(path):
    with path.open() as handle:
        return list(csv.DictReader(handle))


def test_hierarchical_vs_droop_sweep_holds_what_must_hold(tmp_path):
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    result = cli(
        "sweep", H12, "--load", "L4", "--lambda", "0:1:0.1", "--compare", "droop", "--out", tmp_path, "--tol", "1e-12"
    )
    assert result.exit_code == 0, result.output
    hier, droop = _read(tmp_path / "sweep.csv"), _read(tmp_path / "sweep_droop.csv")
    assert len(hier) == len(droop) == 11
    scaling = LoadScaling(case, ["L4"])
    for row in hier:
        assert float(row["frequency_hz"]) == 50.0
        for controller in case.secondary["voltage"]:
            assert abs(float(row[f"{controller['bus']}.v_pu"]) - controller["v_ref_pu"]) < 1e-8
        # every point equals a separate solve of the same load, from a flat start
        alone = mgflow.solve(scaling.scaled_case(float(row["lambda"])), tol=1e-12)
        for bus in alone.buses:
            assert abs(float(row[f"{bus['id']}.v_pu"]) - bus["v_pu"]) < 1e-9
            assert abs(float(row[f"{bus['id']}.angle_deg"]) - bus["angle_deg"]) < 1e-7
    frequencies = [float(r["frequency_hz"]) for r in droop]
    assert all(a > b for a, b in itertools.pairwise(frequencies))  # droop frequency falls with the load
    for h, d in zip(hier, droop, strict=False):
        for bus in ("B3", "B4", "B6", "B9", "B11", "B12"):
            assert float(h[f"{bus}.v_pu"]) > float(d[f"{bus}.v_pu"])  # droop voltages are lower
    compare = _read(tmp_path / "compare.csv")
    assert float(compare[-1]["B4.v_pu.diff"]) == pytest.approx(float(hier[-1]["B4.v_pu"]) - float(droop[-1]["B4.v_pu"]))


def test_nose_point_of_a_resistive_feeder_matches_the_closed_form():
    # V (1 - V) / r = P0 (1 + lambda) has its nose at P = 1 / (4 r), V = 1/2.
    r_ohm, p_kw = 0.8, 12.0
    case = make_case(
        buses=[{"id": "S"}, {"id": "B"}],
        lines=[{"id": "L", "from": "S", "to": "B", "r_ohm": r_ohm}],
        loads=[{"id": "P", "bus": "B", "p_kw": p_kw}],
        sources=[{"id": "G", "bus": "S", "kind": "slack"}],
    )
    r, p = r_ohm / 16.0, p_kw / 10.0
    points = sweep(case, [0.0, 0.5, 1.0])
    scaling = LoadScaling(case, None)
    limit = loadability(scaling, points[-1].result.state, 1.0, step=0.2)
    assert limit.lambda_max == pytest.approx(1 / (4 * r * p) - 1, abs=1e-4)
    nose = int(np.argmax(limit.curve.lam))
    assert limit.curve.states[nose].vm_pu[1] == pytest.approx(0.5, abs=1e-2)
    assert not all(limit.curve.upper)  # the curve goes on past the nose


def test_to_limit_from_the_command_line_reports_and_plots(tmp_path):
    result = cli(
        "sweep",
        CASES / "lab_3dg.yaml",
        "--all-loads",
        "--lambda",
        "0:2:0.5",
        "--to-limit",
        "--out",
        tmp_path,
        "--plot",
        tmp_path / "plots",
        "--pv-buses",
        "PCC2",
    )
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["lambda_max"] > 2.0
    assert "lambda_max" in result.output
    pv = _read(tmp_path / "pv.csv")
    assert {r["branch"] for r in pv} == {"upper", "lower"}
    assert (tmp_path / "plots" / "pv_curves.png").exists()


def test_fail_on_limits_exits_4_and_names_the_point_and_element(tmp_path):
    args = ["sweep", str(CASES / "hierarchical_12bus.yaml"), "--load", "L4", "--lambda", "0:1:0.25"]
    crossing = CliRunner().invoke(main, [*args, "--fail-on", "limits"])
    assert crossing.exit_code == 4
    assert "DG3: capacity" in crossing.output and "lambda 0.5" in crossing.output
    quiet = cli("sweep", H12, "--load", "L4", "--lambda", "0:0.25:0.25", "--fail-on", "limits")
    assert quiet.exit_code == 0, quiet.output


def test_sweep_input_errors():
    base = ["sweep", str(CASES / "lab_3dg.yaml"), "--lambda", "0:1:0.5"]
    assert CliRunner().invoke(main, base).exit_code == 2  # neither --load nor --all-loads
    unknown = CliRunner().invoke(main, [*base, "--load", "NOPE"])
    assert unknown.exit_code == 2 and "NOPE" in unknown.output
    assert (
        CliRunner().invoke(main, ["sweep", str(CASES / "lab_3dg.yaml"), "--all-loads", "--lambda", "1:0:0.1"]).exit_code
        == 2
    )


def _scenarios(tmp_path, n=120, bad=("7",)):
    rng = np.random.default_rng(3)
    lines = ["scenario,L4.p_kw,L12.p_kw,AC10.p_kw"]
    for k in range(n):
        p4 = "5000" if str(k) in bad else f"{rng.uniform(5, 25):.4f}"  # 5000 kW: no solution
        lines.append(f"{k},{p4},{rng.uniform(2, 8):.4f},{rng.uniform(0, 10):.4f}")
    path = tmp_path / "scenarios.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def _rows_by_scenario(path):
    return {r["scenario"]: r for r in _read(path)}


def test_batches_give_identical_results_on_every_executor(tmp_path):
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    steps = read_profile(_scenarios(tmp_path, bad=()), case)
    run_batch(case, steps, tmp_path / "serial.csv")
    run_batch(case, steps, tmp_path / "pool.csv", workers=2)
    serial, pool = _rows_by_scenario(tmp_path / "serial.csv"), _rows_by_scenario(tmp_path / "pool.csv")
    assert len(serial) == 120 and serial == pool
    # and each row is the power flow of its scenario
    alone = mgflow.solve(case.with_values(steps[5].values))
    assert float(serial["5"]["B12.v_pu"]) == alone.buses["B12"]["v_pu"]


def test_dask_local_cluster_gives_the_same_results(tmp_path):
    pytest.importorskip("dask.distributed")
    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    path = tmp_path / "s.csv"
    path.write_text(
        "s,V2.p_kw,V2.q_kvar\n" + "".join(f"{k},{0.5 + 0.05 * k:.3f},{0.2 + 0.01 * k:.3f}\n" for k in range(60))
    )
    steps = read_profile(path, case)
    with local_cluster(processes=True) as cluster:
        run_batch(case, steps, tmp_path / "dask.csv", scheduler=cluster.scheduler_address)
    run_batch(case, steps, tmp_path / "serial.csv")
    assert _rows_by_scenario(tmp_path / "dask.csv") == _rows_by_scenario(tmp_path / "serial.csv")


def test_a_failing_scenario_is_recorded_and_an_interrupted_batch_resumes(tmp_path):
    scenarios = _scenarios(tmp_path, n=60)
    out = tmp_path / "out.csv"
    # An interrupted run: only the first 20 scenarios made it to the file.
    head = "\n".join(scenarios.read_text().splitlines()[:21]) + "\n"
    (tmp_path / "head.csv").write_text(head)
    first = cli("batch", H12, "--scenarios", tmp_path / "head.csv", "--out", out)
    assert first.exit_code == 1  # scenario 7 has no solution
    refused = cli("batch", H12, "--scenarios", scenarios, "--out", out)
    assert refused.exit_code == 2 and "--resume" in refused.output
    resumed = cli("batch", H12, "--scenarios", scenarios, "--out", out, "--resume", "--workers", "2")
    assert resumed.exit_code == 1, resumed.output
    assert "40 scenarios solved now, 20 already done, 1 failed in all" in resumed.output
    rows = _rows_by_scenario(out)
    assert len(rows) == 60
    assert rows["7"]["status"] == "not converged" and "did not converge" in rows["7"]["message"]
    assert all(r["status"] == "converged" for k, r in rows.items() if k != "7")


def test_batch_with_opf(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text(
        "s,V2.p_kw,DG1.s_max_kva,DG2.s_max_kva,DG3.s_max_kva\n0,1.0,2.5,2.5,2.5\n1,2.0,2.0,2.5,2.5\n2,1.5,0.5,0.5,0.5\n"
    )
    out = tmp_path / "o.csv"
    result = cli("batch", CASES / "lab_3dg.yaml", "--scenarios", path, "--out", out, "--opf")
    rows = _rows_by_scenario(out)
    assert rows["0"]["status"] == "optimal" and rows["1"]["status"] == "optimal"
    assert rows["2"]["status"] == "infeasible" and "below the load" in rows["2"]["message"]
    assert result.exit_code == 1


def test_a_line_above_its_thermal_limit_is_reported():
    case = mgflow.load_case(CASES / "grid_feeder.yaml")
    points = sweep(case, [0.0, 0.5, 1.0, 1.5])
    from mgflow.studies.sweep import first_violations

    lines = [v for v in first_violations(case, points) if v.kind == "line"]
    assert lines and lines[0].element == "L01"
    loading = [p.result.lines["L01"]["loading_pct"] for p in points]
    first = next(p.lam for p, x in zip(points, loading, strict=True) if x > 100)
    assert lines[0].lam == first


def test_resume_drops_a_row_cut_off_by_a_kill_and_solves_it_again(tmp_path):
    scenarios = _scenarios(tmp_path, n=30, bad=())
    out = tmp_path / "out.csv"
    assert cli("batch", H12, "--scenarios", scenarios, "--out", out).exit_code == 0
    whole = _rows_by_scenario(out)
    text = out.read_text()
    lines = text.splitlines(keepends=True)
    # killed in the middle of row 11 (a partial last line, as a kill or a full disk leaves)
    out.write_text("".join(lines[:11]) + lines[11][: len(lines[11]) // 2])
    resumed = cli("batch", H12, "--scenarios", scenarios, "--out", out, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert "20 scenarios solved now, 10 already done" in resumed.output
    again = _rows_by_scenario(out)
    assert again == whole  # every row whole, none twice, the cut one solved again
    assert len(out.read_text().splitlines()) == 31


def test_resume_refuses_a_file_of_other_columns(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("s,V2.p_kw\n0,1.0\n1,1.2\n")
    out = tmp_path / "o.csv"
    assert cli("batch", CASES / "lab_3dg.yaml", "--scenarios", path, "--out", out).exit_code == 0
    before = out.read_text()
    refused = cli("batch", CASES / "lab_3dg.yaml", "--scenarios", path, "--out", out, "--resume", "--opf")
    assert refused.exit_code == 2 and "written with other columns" in refused.output
    assert out.read_text() == before


def test_two_batches_cannot_write_one_file(tmp_path):
    import fcntl

    path = tmp_path / "s.csv"
    path.write_text("s,V2.p_kw\n0,1.0\n")
    out = tmp_path / "o.csv"
    out.write_text("")
    with out.open("a") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # another batch holds it
        refused = cli("batch", CASES / "lab_3dg.yaml", "--scenarios", path, "--out", out, "--resume")
    assert refused.exit_code == 2 and "another mgflow run is writing" in refused.output


@pytest.mark.parametrize("address", ["foo", "", "http://127.0.0.1:8786", "tcp://host"])
def test_a_scheduler_address_is_checked(tmp_path, address):
    path = tmp_path / "s.csv"
    path.write_text("s,V2.p_kw\n0,1.0\n")
    out = tmp_path / "o.csv"
    result = cli("batch", CASES / "lab_3dg.yaml", "--scenarios", path, "--out", out, "--scheduler", address)
    assert result.exit_code == 2 and "tcp://host:port" in result.output
    assert not out.exists()


def test_a_port_that_is_not_dask_fails_within_the_bound(tmp_path, monkeypatch):
    """An HTTP server where a scheduler should be: exit 6, not a hang. The bound itself is
    the handshake thread's join (no wall clock here: a loaded machine would fail a clock),
    shown below with a client that never answers."""
    import http.server
    import threading

    pytest.importorskip("dask.distributed")
    from mgflow import cluster

    monkeypatch.setattr(cluster, "CONNECT_S", 0.5)  # the library's own bounds, set small: no answer ends the wait
    monkeypatch.setattr(cluster, "HANDSHAKE_GRACE_S", 0.5)

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            """Not a word from the stand-in server."""

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        path = tmp_path / "s.csv"
        path.write_text("s,V2.p_kw\n0,1.0\n")
        out = tmp_path / "o.csv"
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        result = cli("batch", CASES / "lab_3dg.yaml", "--scenarios", path, "--out", out, "--scheduler", address)
        assert result.exit_code == 6 and "cannot reach the Dask scheduler" in result.output
        assert not out.exists()
    finally:
        server.shutdown()


def test_a_handshake_that_never_answers_ends_at_the_bound(monkeypatch):
    """A client that blocks for ever: connect gives up at its join bound with an
    EnvironmentFaultError that says the bound, and the client is left to its daemon thread."""
    import threading

    from mgflow import cluster
    from mgflow.errors import EnvironmentFaultError

    monkeypatch.setattr(cluster, "CONNECT_S", 0.0)
    monkeypatch.setattr(cluster, "HANDSHAKE_GRACE_S", 0.25)  # the bound is CONNECT_S + this
    never = threading.Event()
    calls: list[str] = []

    def silent(address: str, timeout: str) -> None:
        calls.append(timeout)
        never.wait()

    try:
        with pytest.raises(EnvironmentFaultError, match=r"at tcp://h:1: no Dask handshake within 0.25 s"):
            cluster.connect(silent, "tcp://h:1")
        assert calls == ["0s"]  # asked once, with Dask's own timeout (which does not bound a handshake)
    finally:
        never.set()


def test_batch_opf_on_a_case_the_eopf_cannot_take_fails_once(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("s,L4.p_kw\n0,10\n1,12\n")
    out = tmp_path / "o.csv"
    result = cli("batch", H12, "--scenarios", path, "--out", out, "--opf")
    assert result.exit_code == 2 and "hierarchical" in result.output
    assert not out.exists()


def test_a_sweep_without_a_nose_keeps_its_outputs_and_says_so(tmp_path):
    out, plots = tmp_path / "out", tmp_path / "plots"
    result = cli(
        "sweep", CASES / "lab_3dg.yaml", "--all-loads", "--lambda", "300:301:1", "--to-limit",
        "--out", out, "--plot", plots,
    )  # fmt: skip
    assert result.exit_code == 1
    assert "loadability limit not found" in result.output
    assert (out / "sweep.csv").exists() and "limit_not_found" in json.loads((out / "summary.json").read_text())


def test_sweep_text_plots_and_ignored_options(tmp_path):
    result = cli(
        "sweep", H12, "--all-loads", "--lambda", "0:0.2:0.1", "--plot", tmp_path, "--pv-buses", "B4",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "--pv-buses is ignored without --to-limit" in result.output
    assert "lowest |V| p.u." in result.output and "3 of 3 points converged" in result.output
    assert {"sweep_voltages.png", "sweep_frequency.png"} <= {p.name for p in tmp_path.iterdir()}
    data = json.loads(cli("sweep", H12, "--all-loads", "--lambda", "0:0.2:0.1", "--json").stdout)
    assert data["summary"]["points"] == 3 and len(data["points"]) == 3
