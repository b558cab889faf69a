"""Pickling (issue 24 item 3): a Vehicle and a Cycle load back bit for bit, under every pickle
protocol, through copy/deepcopy, and across a process pool (a simulate in a spawned worker equals
the same simulate in the parent, bit for bit); results and exceptions come back from a worker."""

import copy
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import hess
from conftest import untimed


def bits(a):
    """An array's dtype, shape and bytes: equal bits, NaN and -0.0 included."""
    a = np.asarray(a)
    return a.dtype.str, a.shape, a.tobytes()


def same_vehicle(a, b):
    assert type(b) is hess.Vehicle
    # the resolved TOML prints every f64 in its shortest round-trip form: equal text, equal bits
    assert a.to_toml() == b.to_toml()
    assert a.to_dict() == b.to_dict()
    for f in ("name", "source", "description", "default_cycle"):
        assert getattr(a, f) == getattr(b, f), f


def same_cycle(a, b):
    assert type(b) is hess.Cycle
    assert (a.name, a.steps, len(a), repr(a)) == (b.name, b.steps, len(b), repr(b))
    for f in ("time_s", "speed_kmh", "grade_pct", "payload_kg"):
        assert bits(getattr(a, f)) == bits(getattr(b, f)), f
    assert a.stats() == b.stats()


def same_result(a, b):
    assert untimed(a.summary) == untimed(b.summary)
    assert (a.trace is None) == (b.trace is None)
    if a.trace is not None:
        assert list(a.trace) == list(b.trace)
        for k in a.trace:
            assert bits(a.trace[k]) == bits(b.trace[k]), k


def vehicles():
    return [
        *(hess.Vehicle.preset(n) for n in hess.Vehicle.builtin_names()),
        hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": 1890.123456789}, aging={"temp_k": 308.15}),
        hess.Vehicle.from_toml_str('base = "truck"\nname = "odd"\n[vehicle]\nm_veh_kg = 12345.678\n',
                                   label="mine"),
    ]


def cycles(tmp_path):
    rng = np.random.default_rng(3)
    speed = np.clip(np.cumsum(rng.normal(0, 2.0, 400)), 0, 90) / 3.0  # not short decimals
    speed[0] = speed[-1] = 0.0
    grade = rng.uniform(-3, 3, 400)
    grade[5] = -0.0
    payload = np.where(rng.uniform(size=400) < 0.5, np.nan, rng.uniform(0, 300, 400))
    f = tmp_path / "my route.csv"  # a stem from_arrays would refuse as a name
    f.write_text("time_s,speed_kmh\n0,0\n1,3.3\n2,7.1\n3,0\n")
    return [
        *(hess.Cycle.builtin(n) for n in hess.Cycle.builtin_names()),
        hess.Cycle.from_arrays(speed, grade, payload, name="random"),
        hess.Cycle.from_arrays(speed),
        hess.Cycle.from_csv(f),
    ]


@pytest.mark.parametrize("protocol", range(pickle.HIGHEST_PROTOCOL + 1))
def test_a_vehicle_pickles_bit_for_bit(protocol):
    for v in vehicles():
        same_vehicle(v, pickle.loads(pickle.dumps(v, protocol=protocol)))


@pytest.mark.parametrize("protocol", range(pickle.HIGHEST_PROTOCOL + 1))
def test_a_cycle_pickles_bit_for_bit(protocol, tmp_path):
    for c in cycles(tmp_path):
        same_cycle(c, pickle.loads(pickle.dumps(c, protocol=protocol)))


def test_copy_and_deepcopy(tmp_path):
    v, c = vehicles()[-1], cycles(tmp_path)[-2]
    for f in (copy.copy, copy.deepcopy):
        same_vehicle(v, f(v))
        same_cycle(c, f(c))


def test_a_bad_pickle_is_an_input_error():
    with pytest.raises(hess.InputError, match="pickled vehicle `x`"):
        hess._hess._vehicle_from_state("[vehicle]\nm_veh_kg = 1\n", "x")
    z = np.zeros(3)
    with pytest.raises(hess.InputError, match="unknown source"):
        hess._hess._cycle_from_state("c", z, z, z, "tape", None)


def test_results_and_exceptions_pickle():
    r = hess.simulate("sedan", sc="109s1p", strategy="constant-split=0.3")
    same_result(r, pickle.loads(pickle.dumps(r)))
    c = hess.compare("sedan", sc="109s1p", strategies="battery-only,constant-split=0.3")
    back = pickle.loads(pickle.dumps(c))
    assert untimed(back.summary) == untimed(c.summary) and list(back.trace) == list(c.trace)
    for cls in (hess.HessError, hess.InputError, hess.InfeasibleError):
        e = pickle.loads(pickle.dumps(cls("a message")))
        assert type(e) is cls and str(e) == "a message"


CASES = [
    ("sedan-heavy", "random", "109s1p", "constant-split=0.3"),
    ("truck", None, None, "battery-only"),
    ("sedan", "cltc_p", "109s1p", "mpc=5"),
]


def test_a_simulate_in_a_worker_process_equals_the_parent(tmp_path):
    vs = {
        "sedan-heavy": hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": 1890.5}),
        "truck": hess.Vehicle.preset("truck"),
        "sedan": hess.Vehicle.preset("sedan"),
    }
    cs = {c.name: c for c in cycles(tmp_path)}
    calls = [(vs[v], None if c is None else cs[c], sc, s) for v, c, sc, s in CASES]
    here = [hess.simulate(v, c, sc=sc, strategy=s) for v, c, sc, s in calls]
    # spawn, not fork: the worker imports hess afresh and gets everything through pickle
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        there = [pool.submit(hess.simulate, v, c, sc=sc, strategy=s) for v, c, sc, s in calls]
        # an error in the worker arrives as the same exception with the same message
        bad = pool.submit(hess.simulate, vs["sedan"], sc="10x")
        echo_v = pool.submit(copy.copy, vs["sedan-heavy"])
        echo_c = pool.submit(copy.copy, cs["random"])
        there = [f.result() for f in there]
        with pytest.raises(hess.InputError) as e:
            bad.result()
        same_vehicle(vs["sedan-heavy"], echo_v.result())
        same_cycle(cs["random"], echo_c.result())
    with pytest.raises(hess.InputError) as local:
        hess.simulate(vs["sedan"], sc="10x")
    assert str(e.value) == str(local.value)
    for a, b in zip(here, there):
        same_result(a, b)
