"""The binding's bad-input catalogue: inputs that once crashed the interpreter or were accepted
silently (issue 22), each with the error it gives now; and, in the slow set (HESS_PY_SLOW=1),
a property-based fuzz of every public function's arguments: whatever the input, the call
returns or raises a Python exception, never takes the interpreter down."""

import math
import os

import numpy as np
import pytest

import hess

SLOW = os.environ.get("HESS_PY_SLOW") == "1"


# ---- overrides: cycles and depth (a segfault before) ----

def test_a_self_referencing_overrides_dict_is_an_input_error():
    d = {}
    d["vehicle"] = d
    with pytest.raises(hess.InputError, match=r"override `vehicle\.vehicle`: the value contains itself"):
        hess.Vehicle.preset("sedan", overrides=d)


def test_a_self_referencing_list_is_an_input_error():
    a = []
    a.append(a)
    with pytest.raises(hess.InputError, match=r"override `vehicle\.m_veh_kg\[0\]`: the value contains itself"):
        hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": a})


@pytest.mark.parametrize("levels", [33, 5_000, 100_000])
def test_deep_nesting_is_refused_at_32_levels(levels):
    d = {}
    for _ in range(levels):
        d = {"a": d}
    with pytest.raises(hess.InputError, match="nested deeper than 32 levels") as e:
        hess.Vehicle.preset("sedan", overrides=d)
    assert len(str(e.value)) < 400, "the message must not echo the whole key path"
    a = []
    for _ in range(levels):
        a = [a]
    with pytest.raises(hess.InputError, match="nested deeper than 32 levels"):
        hess.Vehicle.preset("sedan", vehicle={"m_veh_kg": a})


def test_shared_but_acyclic_values_are_not_cycles():
    # the same dict twice side by side is not a cycle: the key error is the preset's own
    t = {"x": 1}
    with pytest.raises(hess.InputError) as e:
        hess.Vehicle.preset("sedan", overrides={"vehicle": t, "battery": t})
    assert "contains itself" not in str(e.value)


def test_a_value_that_changes_the_dict_while_converted_does_not_crash():
    d = {"vehicle": {}}

    class Sneaky:
        def __float__(self):
            d["vehicle"].clear()
            d.clear()
            return 1890.0

    d["vehicle"]["m_veh_kg"] = Sneaky()
    v = hess.Vehicle.preset("sedan", overrides=d)
    assert v.to_dict()["vehicle"]["m_veh_kg"] == 1890.0


# ---- arrays: complex, masked, text (accepted silently or a bare numpy error before) ----

@pytest.mark.parametrize("arr,msg", [
    (np.array([0.0, 1.0 + 2.0j, 0.0]), "speed_kmh: complex values are not accepted"),
    (np.ma.masked_array([0.0, 5.0, 0.0], mask=[0, 1, 0]), "speed_kmh: masked arrays are not accepted"),
    (["0", "x", "0"], "speed_kmh: "),
    ("000", "speed_kmh: expected an array of numbers"),
    ([object(), 1.0, 0.0], "speed_kmh: "),
])
def test_arrays_numpy_would_convert_with_a_loss_are_refused(arr, msg):
    with pytest.raises(hess.InputError, match=msg.replace("(", r"\(")):
        hess.Cycle.from_arrays(arr)


def test_complex_grade_names_grade():
    with pytest.raises(hess.InputError, match="grade_pct: complex"):
        hess.Cycle.from_arrays([0.0, 1.0, 0.0], grade_pct=np.zeros(3, dtype=complex))


# ---- type errors name the parameter ----

def test_type_errors_name_the_parameter():
    with pytest.raises(TypeError, match="vehicle: expected a hess.Vehicle"):
        hess.simulate(5)
    with pytest.raises(TypeError, match="cycle: expected a hess.Cycle"):
        hess.simulate("sedan", cycle=3.5)
    with pytest.raises(TypeError, match="soc_sc0"):
        hess.simulate("sedan", soc_sc0="high")


# ---- Vehicle.from_toml_str: text no file could make worse ----

@pytest.mark.parametrize("text", [
    "a = " + "[" * 100_000 + "]" * 100_000,                 # nesting: toml's recursion limit
    "a = " + "{b = " * 5_000 + "1" + "}" * 5_000,
    "[" + "a." * 50_000 + "b]\nc = 1",                      # a 100 KB dotted key
    "x" * 100_000 + " = 1",                                 # a 100 KB key: the message stays short
    "\x00",
    'base = "sedan"\n[vehicle]\nm_veh_kg = nan\n',
    'base = "sedan"\n[vehicle]\nm_veh_kg = inf\n',
])
def test_from_toml_str_refuses_pathological_text_with_a_short_message(text):
    with pytest.raises(hess.InputError) as e:
        hess.Vehicle.from_toml_str(text)
    assert str(e.value).startswith("<string>") and len(str(e.value)) < 4_000


# ---- the slow set: property-based fuzz of the public functions ----

if SLOW:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    SHORT = hess.Cycle.from_arrays([0.0, 20.0, 30.0, 10.0, 0.0])
    SEDAN = hess.Vehicle.preset("sedan")
    scalars = (st.none() | st.booleans() | st.integers() | st.floats()
               | st.text(max_size=20) | st.binary(max_size=8) | st.complex_numbers())
    keys = st.sampled_from(["vehicle", "battery", "sc_cell", "prices", "era", "m_veh_kg", "cell_ah",
                            "n_parallel", "year", "dp", "x"]) | st.text(max_size=8)
    values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                          | st.dictionaries(keys, inner, max_size=4), max_leaves=20)
    EXPECTED = (hess.HessError, TypeError, ValueError, OverflowError)
    SETTINGS = settings(max_examples=2_500, deadline=5_000, derandomize=True,
                        suppress_health_check=list(HealthCheck))

    @SETTINGS
    @given(st.dictionaries(keys, values, max_size=4))
    def test_fuzz_overrides(over):
        try:
            hess.Vehicle.preset("sedan", overrides=over)
        except EXPECTED:
            pass

    arrays = st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=12)

    @SETTINGS
    @given(arrays, st.none() | arrays, st.none() | arrays, st.text(max_size=30))
    def test_fuzz_cycle_from_arrays(speed, grade, payload, name):
        try:
            hess.Cycle.from_arrays(speed, grade, payload, name)
        except EXPECTED:
            pass

    texts = st.none() | st.text(max_size=30) | st.sampled_from(["109s1p", "0s0p", "1s1p", "2030", "dp",
                                                                "mpc=1e19", "rule", "battery-only"])
    numbers = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**30, 10**30)

    @SETTINGS
    @given(texts, st.text(max_size=30) | st.sampled_from(["battery-only", "mpc=5", "mpc=1e30",
                                                          "constant-split=2", "rule"]),
           texts, numbers)
    def test_fuzz_simulate(sc, strategy, era, soc):
        try:
            hess.simulate(SEDAN, SHORT, sc=sc, strategy=strategy, era=era, soc_sc0=soc, trace=False)
        except EXPECTED:
            pass

    @SETTINGS
    @given(texts, st.text(max_size=40), numbers)
    def test_fuzz_compare(sc, strategies, soc):
        try:
            hess.compare(SEDAN, SHORT, sc=sc, strategies=strategies, soc_sc0=soc, trace=False)
        except EXPECTED:
            pass
    lines = st.sampled_from(['base = "sedan"', 'base = "nope"', "[vehicle]", "[battery]", "[prices]",
                             "[[prices.era]]", "m_veh_kg = 1890", "m_veh_kg = -1", "m_veh_kg = nan",
                             "cell_ah = 1e308", "n_parallel = 0", 'name = "x"', "x = [1, 'a']", "[",
                             "]", "= 1"]) | st.text(max_size=30)

    @SETTINGS
    @given(st.lists(lines, max_size=8))
    def test_fuzz_from_toml_str(ls):
        try:
            hess.Vehicle.from_toml_str("\n".join(ls))
        except EXPECTED:
            pass
else:
    def test_fuzz_is_in_the_slow_set():
        pytest.skip("property-based fuzz: set HESS_PY_SLOW=1 (CI's slow set)")


def test_an_error_quoting_a_100_kb_name_stays_short():
    """Errors are clipped as the CLI clips them: each line at 1,000 characters."""
    with pytest.raises(hess.InputError) as e:
        hess.Vehicle.preset("x" * 100_000)
    assert len(str(e.value)) < 4_000, len(str(e.value))
    with pytest.raises(hess.InputError) as e:
        hess.Cycle.builtin("y" * 100_000)
    assert len(str(e.value)) < 4_000, len(str(e.value))


# ---- a policy for another vehicle (issue 22 item 6) ----

TRUCK = "builtin:drl-bc/truck-chtc_ht-200s5p"
SEDAN_POLICY = "builtin:drl-bc/sedan-cltc_p-109s1p"
TRUCK_ON_SEDAN = ("vehicle truck (this run: sedan)", "SC pack 200s5p (this run: 109s1p)",
                  "action scale 300000 W (this run's DC/DC rating: 50000 W)")


def _trip():
    """The first 200 s of CLTC-P: short, so every call below takes milliseconds."""
    return hess.Cycle.from_arrays(hess.Cycle.builtin("cltc_p").speed_kmh[:200], name="trip")


def _warned(summary):
    w = summary.get("warnings", [])
    assert len(w) == 1, w
    assert TRUCK in w[0] and all(n in w[0] for n in TRUCK_ON_SEDAN), w[0]
    return w[0]


@pytest.mark.parametrize("call", [
    lambda trip, **kw: hess.compare("sedan", trip, sc="109s1p", strategies=f"dp,policy={TRUCK}",
                                    trace=False, **kw),
    lambda trip, **kw: hess.simulate("sedan", trip, sc="109s1p", strategy=f"policy={TRUCK}",
                                     trace=False, **kw),
    lambda trip, **kw: hess.sil("sedan", trip, weights=TRUCK, trace=False, **kw),
    lambda trip, **kw: hess.feasibility("sedan", trip, era="2026", ems=f"policy={TRUCK}", **kw),
], ids=["compare", "simulate", "sil", "feasibility"])
def test_a_policy_of_another_vehicle_is_an_input_error_unless_allowed(call):
    trip = _trip()
    with pytest.raises(hess.InputError, match="allow_foreign_policy=True") as e:
        call(trip)
    assert all(n in str(e.value) for n in TRUCK_ON_SEDAN), str(e.value)
    _warned(call(trip, allow_foreign_policy=True).summary)


def test_a_policy_on_its_own_vehicle_has_no_warning():
    trip = _trip()
    r = hess.compare("sedan", trip, sc="109s1p", strategies=f"policy={SEDAN_POLICY}", trace=False)
    assert r.summary["warnings"] == []
    assert "warnings" not in hess.sil("sedan", trip, weights=SEDAN_POLICY, trace=False).summary
