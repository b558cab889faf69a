"""The Python API against the CLI: same inputs, the same `--json` to the last digit; traces,
exceptions, threads, progress and Ctrl-C."""

import ast
import math
import os
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import hess
from conftest import REPO, untimed

WEIGHTS = "firmware-example/weights/placeholder.bin"


def same(a, b):
    """Exact equality, floats bit for bit (NaN never appears: the JSON has null there)."""
    assert untimed(a) == untimed(b)


@pytest.fixture(scope="module")
def sedan():
    return hess.Vehicle.preset("sedan")


@pytest.fixture(scope="module")
def cltc():
    return hess.Cycle.builtin("cltc_p")


# ---- summaries equal the CLI's --json ----

SIM_CASES = [
    ("sedan", None, None, "battery-only", None),
    ("sedan", "cltc_p", "109s1p", "constant-split=0.3", "2030"),
    ("suv", "cltc_p", "244s1p", "dp", None),
    ("bus", None, "166s1p", "mpc=5", None),
    ("truck", None, None, "battery-only", "2030+"),
]


@pytest.mark.parametrize("vehicle,cycle,sc,strategy,era", SIM_CASES)
def test_simulate_equals_cli(cli, vehicle, cycle, sc, strategy, era):
    args = ["simulate", "--vehicle", vehicle, "--strategy", strategy]
    args += ["--cycle", cycle] if cycle else []
    args += ["--sc", sc] if sc else []
    args += ["--era", era] if era else []
    c = None if cycle is None else hess.Cycle.builtin(cycle)
    r = hess.simulate(hess.Vehicle.preset(vehicle), c, sc=sc, strategy=strategy, era=era)
    same(r.summary, cli.json(*args))
    steps = (c or hess.Cycle.load(hess.Vehicle.preset(vehicle).default_cycle)).steps
    assert r.summary["steps"] == steps
    for name, a in r.trace.items():
        assert isinstance(a, np.ndarray) and a.shape == (steps,), name
        assert a.dtype == (np.bool_ if name.startswith("flag_") else np.float64), name


def test_simulate_soc_sc0_equals_cli(cli, sedan, cltc):
    r = hess.simulate(sedan, cltc, sc="109s1p", strategy="constant-split=0.2", soc_sc0=0.6)
    same(r.summary, cli.json("simulate", "--vehicle", "sedan", "--sc", "109s1p",
                             "--strategy", "constant-split=0.2", "--soc-sc0", "0.6"))


def test_dp_equals_cli(cli, sedan, cltc):
    r = hess.dp(sedan, cltc, sc="109s1p", soc_sc0=0.5, era="2030")
    same(r.summary, cli.json("dp", "--vehicle", "sedan", "--sc", "109s1p", "--soc-sc0", "0.5",
                             "--era", "2030"))
    assert r.trace["soc_sc"].shape == (cltc.steps,)


def test_compare_equals_cli(cli, sedan, cltc):
    s = "battery-only,constant-split=0.3,dp"
    r = hess.compare(sedan, cltc, sc="109s1p", strategies=s)
    same(r.summary, cli.json("compare", "--vehicle", "sedan", "--sc", "109s1p",
                             "--strategies", s))
    assert list(r.trace) == [row["strategy"] for row in r.summary["rows"]]
    for t in r.trace.values():
        assert t["p_d_w"].shape == (cltc.steps,)


@pytest.mark.parametrize("path", ["f32", "int"])
def test_sil_equals_cli(cli, sedan, path):
    r = hess.sil(sedan, weights=WEIGHTS, path=path)
    same(r.summary, cli.json("sil", "--vehicle", "sedan", "--weights", WEIGHTS, "--path", path))
    assert r.trace["u_w"].shape == (r.summary["steps"],)
    assert r.stats["steps"] == r.summary["steps"]


def test_size_equals_cli(cli, sedan, tmp_path):
    out = tmp_path / "size"
    expected = cli.json("size", "--vehicle", "sedan", "--out", str(out), "--fresh", "--quiet")["scenarios"]
    calls = []
    r = hess.size(sedan, out=out, fresh=True, progress=lambda d, t: calls.append((d, t)))
    assert len(expected) == 1
    same(r.summary, expected[0])
    n = r.summary["candidates_total"]
    assert calls and calls[-1] == (n, n)
    assert all(0 < d <= t == n for d, t in calls)
    assert len(r.to_pandas()) == n


def test_feasibility_equals_cli(cli, sedan):
    r = hess.feasibility(sedan, era="2026")
    same(r.summary, cli.json("feasibility", "--vehicle", "sedan", "--era", "2026"))
    assert len(r.to_pandas()) == len(r.summary["rows"])


def test_overrides_equal_a_preset_file(cli, tmp_path):
    f = tmp_path / "heavier.toml"
    f.write_text('base = "sedan"\nname = "sedan-custom"\n[vehicle]\nm_veh_kg = 1890\n'
                 '[aging]\ntemp_k = 308.15\n')
    v = hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": 1890}, aging={"temp_k": 308.15})
    assert v.name == "sedan-custom"
    same(hess.simulate(v).summary, cli.json("simulate", "--vehicle", str(f)))
    # the same overrides as one dict, and from the file
    v2 = hess.Vehicle.preset("sedan", {"vehicle": {"m_veh_kg": 1890}, "aging": {"temp_k": 308.15}})
    assert v2.to_dict() == v.to_dict()
    same(hess.simulate(hess.Vehicle.from_toml(f)).summary, hess.simulate(v).summary)
    # an override on top of a file
    v3 = hess.Vehicle.from_toml(f, vehicle={"m_veh_kg": 1500})
    assert v3.to_dict()["vehicle"]["m_veh_kg"] == 1500


def test_cycles_from_csv_and_arrays_equal_cli(cli, sedan, tmp_path):
    rng = np.random.default_rng(7)
    speed = np.clip(np.cumsum(rng.normal(0, 2.0, 600)), 0, 90)
    speed[0] = speed[-1] = 0.0
    grade = np.round(rng.uniform(-3, 3, 600), 3)
    f = tmp_path / "mine.csv"
    f.write_text("time_s,speed_kmh,grade_pct\n"
                 + "".join(f"{k},{repr(float(v))},{repr(float(g))}\n"
                           for k, (v, g) in enumerate(zip(speed, grade))))
    expected = cli.json("simulate", "--vehicle", "sedan", "--cycle", str(f), "--sc", "109s1p",
                        "--strategy", "constant-split=0.4")
    for c in (hess.Cycle.from_csv(f), hess.Cycle.from_arrays(speed, grade, name="mine")):
        r = hess.simulate(sedan, c, sc="109s1p", strategy="constant-split=0.4")
        same(r.summary, expected)
        assert r.trace["time_s"].shape == (599,) and c.steps == 599
    np.testing.assert_array_equal(hess.Cycle.from_csv(f).speed_kmh, speed)


# ---- errors: the CLI's message, the right exception ----

@pytest.mark.parametrize("call,args", [
    (lambda: hess.Vehicle.preset("sedna"), ["simulate", "--vehicle", "sedna"]),
    (lambda: hess.Cycle.load("nocycle"), ["simulate", "--vehicle", "sedan", "--cycle", "nocycle"]),
    (lambda: hess.simulate("sedan", sc="10x"), ["simulate", "--vehicle", "sedan", "--sc", "10x"]),
    (lambda: hess.simulate("sedan", strategy="warp"),
     ["simulate", "--vehicle", "sedan", "--strategy", "warp"]),
    (lambda: hess.simulate("sedan", strategy="dp"), ["simulate", "--vehicle", "sedan", "--strategy", "dp"]),
    (lambda: hess.simulate("sedan", era="1999"), ["simulate", "--vehicle", "sedan", "--era", "1999"]),
    (lambda: hess.simulate("sedan", sc="109s1p", soc_sc0=0.1),
     ["simulate", "--vehicle", "sedan", "--sc", "109s1p", "--soc-sc0", "0.1"]),
    (lambda: hess.dp("sedan"), ["dp", "--vehicle", "sedan"]),
    (lambda: hess.compare("sedan", strategies="battery-only,nope", sc="109s1p"),
     ["compare", "--vehicle", "sedan", "--sc", "109s1p", "--strategies", "battery-only,nope"]),
    (lambda: hess.sil("sedan", weights="no/such.bin"),
     ["sil", "--vehicle", "sedan", "--weights", "no/such.bin"]),
    (lambda: hess.size("sedan", rule="cheapest"),
     ["size", "--vehicle", "sedan", "--rule", "cheapest", "--out", "/nonexistent/x"]),
    (lambda: hess.feasibility("sedan", ems="magic"), ["feasibility", "--vehicle", "sedan", "--ems", "magic"]),
])
def test_bad_input_raises_input_error_with_the_cli_message(cli, call, args):
    with pytest.raises(hess.InputError) as e:
        call()
    assert str(e.value) == cli.error(*args)


def test_bad_preset_files_and_overrides(cli, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('base = "sedan"\n[vehicle]\nm_veh_kg = -5\nwheels = 3\n')
    with pytest.raises(hess.InputError) as e:
        hess.Vehicle.from_toml(f)
    assert str(e.value) == cli.error("simulate", "--vehicle", str(f))
    assert "vehicle.m_veh_kg" in str(e.value) and "vehicle.wheels" in str(e.value)
    with pytest.raises(hess.InputError, match=r"key `vehicle\.m_veh_kg`"):
        hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": "heavy"})
    with pytest.raises(hess.InputError, match=r"override `vehicle\.m_veh_kg`"):
        hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": object()})


def test_bad_cycles(cli, tmp_path):
    f = tmp_path / "neg.csv"
    f.write_text("time_s,speed_kmh\n0,0\n1,-4\n2,0\n")
    with pytest.raises(hess.InputError) as e:
        hess.Cycle.from_csv(f)
    assert str(e.value) == cli.error("simulate", "--vehicle", "sedan", "--cycle", str(f))
    with pytest.raises(hess.InputError, match=r"arrays:3: .*speed_kmh.*negative"):
        hess.Cycle.from_arrays([0.0, -4.0, 0.0])
    with pytest.raises(hess.InputError, match="NaN"):
        hess.Cycle.from_arrays([0.0, math.nan, 0.0])
    with pytest.raises(hess.InputError, match="grade_pct has 2 values, speed_kmh has 3"):
        hess.Cycle.from_arrays([0.0, 1.0, 0.0], grade_pct=[0.0, 1.0])
    with pytest.raises(hess.InputError, match="1-D"):
        hess.Cycle.from_arrays(np.zeros((2, 2)))
    with pytest.raises(hess.InputError):
        hess.Cycle.from_arrays([0.0])


def test_infeasible_raises_infeasible_error(cli, sedan, tmp_path):
    # The limits cannot be met with a 1s1p pack: by default the DP minimises the unserved
    # energy and reports it (issue 20); with shortfall="off" it refuses, as the CLI does.
    r = hess.dp(sedan, sc="1s1p", trace=False)
    assert r.summary["shortfall_mode"] and r.summary["unserved_energy_kwh"] > 0
    assert r.summary["unserved_steps"]
    with pytest.raises(hess.InfeasibleError) as e:
        hess.dp(sedan, sc="1s1p", shortfall="off")
    assert str(e.value) == cli.error("dp", "--vehicle", "sedan", "--sc", "1s1p", "--shortfall", "off")
    with pytest.raises(hess.InputError):
        hess.dp(sedan, sc="1s1p", shortfall="maybe")
    f = tmp_path / "fast.csv"
    f.write_text("time_s,speed_kmh\n0,0\n1,300\n2,300\n")
    with pytest.raises(hess.InfeasibleError) as e:
        hess.simulate(sedan, hess.Cycle.from_csv(f))
    assert str(e.value) == cli.error("simulate", "--vehicle", "sedan", "--cycle", str(f))
    assert issubclass(hess.InfeasibleError, hess.HessError)
    assert issubclass(hess.InputError, hess.HessError)


# ---- threads, progress, Ctrl-C ----

def test_thread_pool_gives_the_sequential_results():
    cases = [(v, sc, s) for v, sc in (("sedan", "109s1p"), ("suv", "244s1p"))
             for s in ("battery-only", "constant-split=0.25", "constant-split=0.5")] * 2
    vehicles = {v: hess.Vehicle.preset(v) for v in ("sedan", "suv")}

    def run(case):
        v, sc, s = case
        return hess.simulate(vehicles[v], sc=sc, strategy=s)

    sequential = [run(c) for c in cases]
    with ThreadPoolExecutor(max_workers=2) as pool:
        parallel = list(pool.map(run, cases))
    for a, b in zip(sequential, parallel):
        assert a.summary == b.summary
        assert a.trace.keys() == b.trace.keys()
        for k in a.trace:
            np.testing.assert_array_equal(a.trace[k], b.trace[k])


def test_progress_exception_stops_the_sweep(sedan, tmp_path):
    class Stop(Exception):
        pass

    def cb(done, total):
        raise Stop

    with pytest.raises(Stop):
        hess.size(sedan, out=tmp_path, fresh=True, progress=cb)


def test_ctrl_c_stops_a_sweep_and_a_rerun_resumes(sedan, tmp_path):
    # SIGINT from another thread once the first candidate is done: Python's handler runs when
    # the waiting call polls for signals (not inside the callback), as for a real Ctrl-C
    seen = []

    def interrupt():
        time.sleep(0.05)  # let the callback return first
        os.kill(os.getpid(), signal.SIGINT)

    def progress(done, total):
        seen.append(done)
        if len(seen) == 1:
            threading.Thread(target=interrupt).start()

    with pytest.raises(KeyboardInterrupt):
        hess.size("suv", out=tmp_path, fresh=True, progress=progress)
    r = hess.size("suv", out=tmp_path)
    total = r.summary["candidates_total"]
    assert seen and seen[-1] < total, seen
    assert r.summary["resumed"] > 0 and r.summary["computed_now"] > 0, r.summary
    assert r.summary["resumed"] + r.summary["computed_now"] == total


# ---- results and the stub ----

def test_to_pandas(sedan, cltc):
    pd = pytest.importorskip("pandas")
    df = hess.simulate(sedan, cltc).to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == cltc.steps
    assert df["soc_bat"].dtype == np.float64
    c = hess.compare(sedan, cltc, sc="109s1p", strategies="battery-only,constant-split=0.3")
    assert list(c.to_pandas().index) == ["battery-only", "constant-split=0.3"]
    with pytest.raises(ValueError, match="trace=False"):
        hess.simulate(sedan, cltc, trace=False).to_pandas()


def test_trace_false_has_no_trace_and_the_same_summary(sedan, cltc):
    a = hess.simulate(sedan, cltc, trace=False)
    assert a.trace is None
    assert a.summary == hess.simulate(sedan, cltc).summary


def test_the_stub_names_every_binding():
    stub = ast.parse((Path(hess.__file__).parent / "_hess.pyi").read_text())
    declared = {n.name for n in stub.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    declared |= {t.id for n in stub.body if isinstance(n, ast.AnnAssign) for t in [n.target]}
    public = {n for n in dir(hess._hess) if not n.startswith("__")}
    assert public <= declared, public - declared
    for cls in ("Vehicle", "Cycle"):
        node = next(n for n in stub.body if isinstance(n, ast.ClassDef) and n.name == cls)
        members = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        real = {m for m in dir(getattr(hess._hess, cls)) if not m.startswith("_")}
        assert real <= members, (cls, real - members)
