"""Python as its users expect (issue 24 item 3): Vehicle.from_toml_str, Cycle.to_pandas and the
to_polars() methods (with a clear ImportError without polars), numpydoc docstrings on every
public callable, a clean dir(hess), and the extension's stub checked by mypy's stubtest."""

import doctest
import inspect
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import hess
from conftest import REPO

HEAVY = 'base = "sedan"\nname = "sedan-custom"\n[vehicle]\nm_veh_kg = 1890\n'


# ---- Vehicle.from_toml_str ----

def test_from_toml_str_equals_from_toml(tmp_path):
    f = tmp_path / "heavy.toml"
    f.write_text(HEAVY)
    a, b = hess.Vehicle.from_toml(f), hess.Vehicle.from_toml_str(HEAVY)
    assert b.source == "<string>"
    # the default description names the file, or the label
    assert a.description.endswith("heavy.toml") and b.description.endswith("<string>")
    assert {**a.to_dict(), "description": ""} == {**b.to_dict(), "description": ""}
    assert hess.simulate(a).summary["cost_per_100km"] == hess.simulate(b).summary["cost_per_100km"]
    # overrides as for from_toml, as a dict and as keyword tables
    c = hess.Vehicle.from_toml_str(HEAVY, {"vehicle": {"m_veh_kg": 1500}}, label="x.toml")
    d = hess.Vehicle.from_toml_str(HEAVY, vehicle={"m_veh_kg": 1500})
    assert c.to_dict()["vehicle"]["m_veh_kg"] == d.to_dict()["vehicle"]["m_veh_kg"] == 1500
    assert c.source == "x.toml"
    # a full resolved preset loads back as itself
    for name in hess.Vehicle.builtin_names():
        v = hess.Vehicle.preset(name)
        assert hess.Vehicle.from_toml_str(v.to_toml()).to_toml() == v.to_toml()


@pytest.mark.parametrize("text", [
    'base = "sedan"\n[vehicle\nm_veh_kg = 1890\n',           # TOML syntax: names the line
    'base = "sedan"\n[vehicle]\nm_veh_kg = -5\nwheels = 3\n',  # bad value, unknown key
    'base = "sedna"\n',                                         # unknown base
])
def test_from_toml_str_errors_are_the_files_with_the_label(cli, tmp_path, text):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(hess.InputError) as from_file:
        hess.Vehicle.from_toml(f)
    with pytest.raises(hess.InputError) as from_str:
        hess.Vehicle.from_toml_str(text)
    assert str(from_file.value) == cli.error("simulate", "--vehicle", str(f))
    assert str(from_str.value) == str(from_file.value).replace(str(f), "<string>")
    assert "<string>" in str(from_str.value)
    with pytest.raises(hess.InputError, match="mine.toml"):
        hess.Vehicle.from_toml_str(text, label="mine.toml")


def test_from_toml_str_names_the_line_and_the_key():
    with pytest.raises(hess.InputError, match=r"<string>.*line 2"):
        hess.Vehicle.from_toml_str('base = "sedan"\n[vehicle\n')
    with pytest.raises(hess.InputError, match=r"<string>.*vehicle\.m_veh_kg"):
        hess.Vehicle.from_toml_str('base = "sedan"\n[vehicle]\nm_veh_kg = -5\n')


# ---- DataFrames ----

def test_cycle_to_pandas():
    pd = pytest.importorskip("pandas")
    c = hess.Cycle.from_arrays([0.0, 10.0, 20.0, 0.0], [0.0, 1.5, -1.0, 0.0],
                               [np.nan, 80.0, 80.0, np.nan])
    df = c.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == ["time_s", "speed_kmh", "grade_pct", "payload_kg"]
    for col in df.columns:
        assert df[col].dtype == np.float64
        np.testing.assert_array_equal(df[col].to_numpy(), getattr(c, col))
    assert len(hess.Cycle.builtin("cltc_p").to_pandas()) == 1801


def test_to_polars_equals_to_pandas():
    pl = pytest.importorskip("polars")
    pytest.importorskip("pandas")
    c = hess.Cycle.builtin("cltc_p")
    df = c.to_polars()
    assert isinstance(df, pl.DataFrame) and df.columns == list(c.to_pandas().columns)
    for col in df.columns:
        np.testing.assert_array_equal(df[col].to_numpy(), c.to_pandas()[col].to_numpy())
    r = hess.simulate("sedan", c, sc="109s1p", strategy="constant-split=0.3")
    t, p = r.to_polars(), r.to_pandas().reset_index()
    assert t.columns == list(p.columns) and t.height == c.steps
    for col in t.columns:
        np.testing.assert_array_equal(t[col].to_numpy(), p[col].to_numpy())
    assert t["flag_trace_miss"].dtype == pl.Boolean
    with pytest.raises(ValueError, match="trace=False"):
        hess.simulate("sedan", c, trace=False).to_polars()
    cmp = hess.compare("sedan", c, sc="109s1p", strategies="battery-only,constant-split=0.3")
    assert cmp.to_polars()["strategy"].to_list() == list(cmp.to_pandas().index)
    # size and feasibility: the same tables from stored summaries (their runs are test_api's)
    rows = [{"sc": "40s1p", "cost": 1.5, "score": {"a": 1.0, "b": None}},
            {"sc": "70s1p", "cost": 2.5, "score": {"a": None, "b": 2.0}}]
    s = hess.SizeResult({"candidates": rows})
    assert s.to_polars().height == len(s.to_pandas()) == 2
    f = hess.FeasibilityResult({"rows": rows})
    assert f.to_polars().columns == list(f.to_pandas().columns) == ["sc", "cost", "score.a", "score.b"]


@pytest.mark.parametrize("module,extra", [("polars", "hess[polars]"), ("pandas", "hess[pandas]")])
def test_a_missing_dataframe_library_names_the_extra(monkeypatch, module, extra):
    monkeypatch.setitem(sys.modules, module, None)  # `import polars` now raises ImportError
    method = "to_" + module
    c = hess.Cycle.from_arrays([0.0, 1.0, 0.0])
    r = hess.simulate("sedan", "cltc_p")
    for obj in (c, r):
        with pytest.raises(ImportError, match=rf"{method}\(\) needs {module}.*{re.escape(extra)}"):
            getattr(obj, method)()


# ---- docstrings ----

def public_callables():
    """(qualified name, object, kind) of every public class, function, method and property."""
    for name in hess.__all__:
        obj = getattr(hess, name)
        if isinstance(obj, type) and issubclass(obj, BaseException):
            yield name, obj, "exception"
            continue
        if isinstance(obj, type):
            yield name, obj, "class"
            for m, member in vars(obj).items():
                if m.startswith("_"):
                    continue
                if isinstance(member, property):
                    yield f"{name}.{m}", member.fget, "property"
                elif isinstance(member, (classmethod, staticmethod)):
                    yield f"{name}.{m}", member.__func__, "method"
                elif callable(member):
                    yield f"{name}.{m}", member, "method"
            continue
        yield name, obj, "function"


def parameters(f):
    return [p for p in inspect.signature(f).parameters if p not in ("self", "cls")]


def test_every_public_callable_has_a_numpydoc_docstring():
    missing = []
    for name, obj, kind in public_callables():
        doc = inspect.getdoc(obj) or ""
        if not doc.strip():
            missing.append(f"{name}: no docstring")
            continue
        if kind in ("function", "method"):
            if parameters(obj) and "Parameters\n----------" not in doc:
                missing.append(f"{name}: no Parameters section")
            if "Returns\n-------" not in doc:
                missing.append(f"{name}: no Returns section")
            if "Examples\n--------" not in doc:
                missing.append(f"{name}: no Examples section")
        if kind == "class" and "Examples\n--------" not in doc:
            missing.append(f"{name}: no Examples section")
        if kind == "function" and "Raises\n------" not in doc:
            missing.append(f"{name}: no Raises section")
        # every parameter is described (numpydoc: `name : type`)
        if kind in ("function", "method"):
            for p in parameters(obj):
                label = "**" + p if inspect.signature(obj).parameters[p].kind == inspect.Parameter.VAR_KEYWORD else p
                if f"\n{label} :" not in "\n" + doc:
                    missing.append(f"{name}: parameter {p} not described")
    assert not missing, "\n".join(missing)


def test_the_docstring_examples_run():
    # every example not marked +SKIP (those need a DP, a sweep or files): a few simulates
    finder = doctest.DocTestFinder(recurse=False)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    tests = finder.find(hess, "hess", globs={"hess": hess})
    for name, obj, _ in public_callables():
        tests += finder.find(obj, name, module=False, globs={"hess": hess})
    for t in tests:
        runner.run(t)
    r = runner.summarize(verbose=False)
    assert r.failed == 0 and r.attempted > 30, r


# ---- dir(hess) ----

def test_dir_is_the_api():
    names = set(dir(hess))
    public = {n for n in names if not n.startswith("_")}
    assert public == set(hess.__all__), public ^ set(hess.__all__)
    private = {n for n in names if n.startswith("_") and not (n.startswith("__") and n.endswith("__"))}
    assert private == {"_api", "_hess"}, private
    ns = {}
    exec("from hess import *", ns)
    assert set(ns) - {"__builtins__"} == set(hess.__all__)
    for name in hess.__all__:
        assert getattr(hess, name).__module__ == "hess", name


# ---- the stub, checked against the extension ----

def test_stubtest_finds_no_error(tmp_path):
    pytest.importorskip("mypy")
    allowlist = Path(__file__).with_name("stubtest-allowlist.txt")
    t0 = time.perf_counter()
    p = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "hess", "--allowlist", str(allowlist)],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )
    print(f"stubtest: {time.perf_counter() - t0:.1f} s")
    assert p.returncode == 0, p.stdout + p.stderr


def test_soc0_is_the_deprecated_name_of_soc_sc0():
    """One name per concept (issue 23): ``soc_sc0`` on dp and compare as on simulate and sil;
    ``soc0=`` still works for one release, with a DeprecationWarning."""
    kw = dict(sc="109s1p", strategies="battery-only,constant-split=0.3", trace=False)
    new = hess.compare("sedan", "cltc_p", soc_sc0=0.7, **kw)
    with pytest.warns(DeprecationWarning, match="soc_sc0"):
        old = hess.compare("sedan", "cltc_p", soc0=0.7, **kw)
    assert [r["cost_per_100km"] for r in new.summary["rows"]] == \
        [r["cost_per_100km"] for r in old.summary["rows"]]
    assert new.summary["soc_sc0"] == 0.7
    with pytest.warns(DeprecationWarning):
        d = hess.dp("sedan", "cltc_p", sc="109s1p", soc0=0.7, trace=False)
    assert d.summary == hess.dp("sedan", "cltc_p", sc="109s1p", soc_sc0=0.7, trace=False).summary
