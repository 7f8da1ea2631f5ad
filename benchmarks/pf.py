"""Power-flow benchmarks (issue: foundation, section 7). Prints a table; asserts nothing.

    python benchmarks/pf.py            # everything (pandapower rows need mgflow[bench])
    python benchmarks/pf.py --quick    # fewer repetitions

Each row: the measured median, the target, and where the same process can run one, an
anchor and the ratio measured / anchor.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

import mgflow
from mgflow.cases import synthetic

sys.path.insert(0, str(Path(__file__).parent))
from common import Table, median_time, seconds

ROOT = Path(__file__).resolve().parents[1]
TABLE = Table()
row = TABLE.add


def numpy_reference() -> None:
    """The anchor: a fixed amount of small-array numpy work, the kind a 12-bus Newton
    iteration is made of (ufuncs on arrays of 24, each a microsecond or two), so that the
    ratio says how fast the power flow is on this machine at this moment."""
    angle = np.linspace(0.0, 1.0, 24)
    for _ in range(250):
        voltage = np.exp(1j * angle)
        angle = 0.5 * (angle + voltage.real)


def bench_12bus(repeat: int) -> None:
    case = mgflow.load_case(ROOT / "cases" / "hierarchical_12bus.yaml")
    anchor = median_time(numpy_reference, repeat)
    anchor_text = f"numpy reference (250 x 3 ufuncs on 24 values) {seconds(anchor)}"
    measured = median_time(lambda: mgflow.solve(case), repeat)
    # The case's network and equations are compiled at its first solve and kept with it.
    row("hierarchical_12bus, loaded case -> result", measured, "<= 1 ms", anchor_text, f"{measured / anchor:.3f}")
    # The thesis's MATLAB figure (0.145 s) is a published anchor, not run here.
    row("hierarchical_12bus vs the thesis", measured, "-", "thesis MATLAB 145 ms", f"{measured / 0.145:.4f}")


def bench_cli(repeat: int) -> None:
    cmd = [sys.executable, "-m", "mgflow", "solve", str(ROOT / "cases" / "hierarchical_12bus.yaml")]
    bare = [sys.executable, "-c", "pass"]
    measured = median_time(lambda: subprocess.run(cmd, check=True, capture_output=True), repeat)
    interpreter = median_time(lambda: subprocess.run(bare, check=True, capture_output=True), repeat)
    row(
        "mgflow solve hierarchical_12bus, whole process",
        measured,
        "<= 0.5 s",
        f"python -c pass {seconds(interpreter)}",
        f"{measured / interpreter:.2f}",
    )


def bench_synthetic(repeat: int) -> None:
    for n_bus, n_dg in ((100, 10), (1000, 50), (10000, 300)):
        case = synthetic(n_bus, n_dg, seed=1)
        measured = median_time(lambda case=case: mgflow.solve(case), repeat if n_bus < 10000 else max(3, repeat // 4))
        target = "<= 0.2 s" if n_bus == 10000 else "-"
        row(f"synthetic droop island, {n_bus} buses / {n_dg} units", measured, target)


def bench_pegase(repeat: int) -> None:
    try:
        import pandapower as pp
        import pandapower.networks as pn
        from pandapower.converter.matpower.to_mpc import to_mpc
    except ImportError:
        row("case9241pegase", "skipped", "ratio <= 0.8", "pandapower not installed (pip install mgflow[bench])")
        return
    from mgflow.case.matpower import case_from_matpower

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        net = pn.case9241pegase()
        mpc = to_mpc(net, init="flat")
    mpc = mpc.get("mpc", mpc)
    case = case_from_matpower(mpc["baseMVA"], mpc["bus"], mpc["gen"], mpc["branch"], name="case9241pegase")
    result = mgflow.solve(case)
    ours = median_time(lambda: mgflow.solve(case), repeat)

    def runpp(**options: object) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pp.runpp(net, **options)

    try:
        import numba  # noqa: F401

        jit = True
    except ImportError:
        jit = False  # pandapower falls back to plain Python: say so in the anchor's name
    theirs = median_time(lambda: runpp(numba=jit, lightsim2grid=False), repeat)
    v_ref = net.res_bus.vm_pu.to_numpy()
    a_ref = net.res_bus.va_degree.to_numpy()
    by_id = {b["id"]: b for b in result.buses}
    order = [str(int(i)) for i in mpc["bus"][:, 0]]
    dv = max(abs(by_id[i]["v_pu"] - v) for i, v in zip(order, v_ref, strict=True))
    da = max(abs(np.radians(by_id[i]["angle_deg"] - a)) for i, a in zip(order, a_ref, strict=True))
    agree = f"max |dV| {dv:.1e} p.u., max |d angle| {da:.1e} rad"
    print(f"  case9241pegase agreement with pandapower: {agree}", file=sys.stderr)
    row(
        f"case9241pegase, loaded case -> result ({result.iterations} iterations; {agree})",
        ours,
        "ratio <= 0.8",
        f"pandapower runpp {'numba' if jit else 'without numba'} {seconds(theirs)}",
        f"{ours / theirs:.2f}",
    )
    try:
        import lightsim2grid  # noqa: F401
    except ImportError:
        row("case9241pegase vs lightsim2grid", "-", "record ~21 ms", "lightsim2grid not installed")
        return
    ls = median_time(lambda: runpp(lightsim2grid=True), repeat)
    row(
        "case9241pegase vs lightsim2grid (KLU)",
        ours,
        "record to approach",
        f"runpp lightsim2grid {seconds(ls)}",
        f"{ours / ls:.2f}",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--only-12bus", action="store_true", help="the in-process 12-bus rows alone")
    args = parser.parse_args()
    many, few = (50, 5) if args.quick else (500, 15)
    bench_12bus(many)
    if args.only_12bus:
        TABLE.print()
        return
    bench_cli(few)
    bench_synthetic(few)
    bench_pegase(few)
    TABLE.print()


if __name__ == "__main__":
    main()
