//! `hess._hess`: the Python binding of the hess library. Every function calls the same
//! `hess::api` function as the CLI command of the same name and hands back the value the CLI
//! prints with `--json` (as Python dicts and lists) and the per-step trace as numpy arrays built
//! from `Vec<f64>` (one copy, no per-element Python objects). No number is computed here.
//!
//! The public, typed API is the pure-Python package `hess` (python/hess/__init__.py), which wraps
//! these functions in result objects.

use hess::api::{self, ErrorKind};
use hess::ems::ForeignPolicy;
use hess::sim::simulate::{RunResult, TraceRow};
use hess::sizing::sweep::Hook;
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// The extension's Rust allocator. With the C library's malloc, a `simulate` called from Python
/// cost 2.3× the in-process Rust call on some runs and 1.25× on others: the trace buffers
/// (~300 KB a call) sit at the top of the heap, which glibc trims back to the OS when Python
/// frees them, so the next call page-faults them in again; the in-process loop reuses them
/// (`MALLOC_TOP_PAD_=64M` alone brought the ratio to 1.23). mimalloc keeps freed pages for reuse.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

// The exceptions are named `hess.X` (their `__module__` is `hess`, which exports them): an
// exception raised in a worker process pickles by that name and unpickles in the parent.
create_exception!(
    hess,
    HessError,
    PyException,
    "Base of every hess error; the message is the CLI's."
);
create_exception!(
    hess,
    InputError,
    HessError,
    "Bad input: a name, file, key or value (the message names it)."
);
create_exception!(
    hess,
    InfeasibleError,
    HessError,
    "The scenario cannot be driven or solved within its limits."
);

/// A library error as the Python exception of its kind, with the CLI's message (`error: ` off).
///
/// Clipped as the CLI clips its messages (every line to
/// [`hess::io::text::MAX_MESSAGE_LINE_CHARS`], control characters escaped): an error quoting a
/// 100 KB name stays a few KB.
fn py_err(e: anyhow::Error) -> PyErr {
    let msg = hess::io::text::clip_message(&format!("{e:#}"), &[]);
    match api::error_kind(&e) {
        ErrorKind::Input => InputError::new_err(msg),
        ErrorKind::Infeasible => InfeasibleError::new_err(msg),
        ErrorKind::Interrupted => PyKeyboardInterrupt::new_err(msg),
        ErrorKind::Other => HessError::new_err(msg),
    }
}

fn input_err(msg: String) -> PyErr {
    InputError::new_err(hess::io::text::clip_message(&msg, &[]))
}

// ---- JSON values and traces to Python ----

/// A serde value as Python objects, numbers as they would be printed and parsed back
/// (`json.loads` of the CLI's output gives equal objects).
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_u64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| json_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

fn to_py<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let value = serde_json::to_value(v).map_err(|e| HessError::new_err(e.to_string()))?;
    json_to_py(py, &value)
}

/// The trace as one numpy array per quantity (the CSV trace's columns; the two text flags as
/// booleans: limited or not, and empty/full battery). The numbers are written in one pass over
/// the rows into one (quantities × steps) buffer that numpy takes over without a copy, the flags
/// into another, and each dict entry is a contiguous row view of them: two allocations per call
/// instead of one per quantity.
fn trace_to_py<'py>(py: Python<'py>, rows: &[TraceRow]) -> PyResult<Bound<'py, PyDict>> {
    macro_rules! columns {
        ($($f:ident),* $(,)?) => {{
            const NAMES: &[&str] = &[$(stringify!($f)),*];
            let n = rows.len();
            let mut data = vec![0.0_f64; NAMES.len() * n];
            for (k, r) in rows.iter().enumerate() {
                let mut _i = 0;
                $(
                    data[_i * n + k] = r.$f as f64;
                    _i += 1;
                )*
            }
            (NAMES, data)
        }};
    }
    let (names, data) = columns!(
        k,
        time_s,
        v_mean_kmh,
        gear,
        motor_torque_nm,
        motor_rpm,
        p_d_w,
        u_w,
        p_sc_w,
        i_sc_a,
        p_bat_w,
        i_bat_a,
        p_bat_int_w,
        voc_v,
        v_cell_terminal_v,
        soc_bat,
        soc_sc,
        dq_loss,
        cost_deg_cny,
        cost_ele_cny,
        loss_bat_w,
        loss_sc_w,
        loss_dcdc_w,
        shortfall_w,
        battery_window_w,
        trace_miss_w,
        friction_w,
    );
    let flags: [(&str, Flag); 5] = [
        ("flag_over_limit", |r| r.flag_over_limit),
        ("flag_trace_miss", |r| r.flag_trace_miss),
        ("flag_sc_limited", |r| !r.flag_sc_limited.is_empty()),
        ("flag_battery_empty", |r| r.flag_battery_window == "Empty"),
        ("flag_battery_full", |r| r.flag_battery_window == "Full"),
    ];
    let n = rows.len();
    let mut bits = Vec::with_capacity(flags.len() * n);
    for (_, f) in &flags {
        bits.extend(rows.iter().map(f));
    }
    let numbers = numpy::PyArray1::from_vec(py, data)
        .reshape([names.len(), n])
        .map_err(|e| HessError::new_err(e.to_string()))?;
    let booleans = numpy::PyArray1::from_vec(py, bits)
        .reshape([flags.len(), n])
        .map_err(|e| HessError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    for (i, name) in names.iter().enumerate() {
        d.set_item(name, numbers.get_item(i)?)?;
    }
    for (i, (name, _)) in flags.iter().enumerate() {
        d.set_item(name, booleans.get_item(i)?)?;
    }
    Ok(d)
}

/// A boolean column of the trace.
type Flag = fn(&TraceRow) -> bool;

/// `(summary, trace or None)`.
fn run_to_py<'py, T: serde::Serialize>(
    py: Python<'py>,
    summary: &T,
    run: &RunResult,
    with_trace: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let trace = if with_trace {
        trace_to_py(py, &run.trace)?.into_any()
    } else {
        py.None().into_bound(py)
    };
    PyTuple::new(py, [to_py(py, summary)?, trace])
}

// ---- Long calls: GIL released, Ctrl-C and the progress callback on the calling thread ----

/// Run `f` on a worker thread while this thread, with the GIL released between polls, checks
/// for Ctrl-C every 50 ms and calls `progress(done, total)` when the count moves. Ctrl-C (or an
/// exception from `progress`) stops a sweep through its hook before the next candidate (the
/// finished ones are stored, so a rerun resumes) and is raised once the worker has stopped; a
/// second Ctrl-C while waiting returns at once and leaves the worker to finish on its own.
fn run_long<T: Send + 'static>(
    py: Python<'_>,
    progress: Option<PyObject>,
    f: impl FnOnce(Hook) -> anyhow::Result<T> + Send + 'static,
) -> PyResult<T> {
    let done = Arc::new(AtomicUsize::new(0));
    let total = Arc::new(AtomicUsize::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let hook = {
        let (done, total, stop) = (done.clone(), total.clone(), stop.clone());
        Hook(Some(Arc::new(move |d, t| {
            total.store(t, Ordering::Relaxed);
            done.store(d, Ordering::Relaxed);
            !stop.load(Ordering::Relaxed)
        })))
    };
    let (tx, rx) = mpsc::channel();
    // a Receiver is Send but not Sync; the closure below borrows it from another thread
    let rx = std::sync::Mutex::new(rx);
    std::thread::Builder::new()
        .name("hess-worker".into())
        .spawn(move || {
            let _ = tx.send(f(hook));
        })
        .map_err(|e| HessError::new_err(format!("cannot start a worker thread: {e}")))?;
    let mut told = None;
    let mut pending: Option<PyErr> = None;
    loop {
        let got = py.allow_threads(|| match rx.lock() {
            Ok(rx) => rx.recv_timeout(Duration::from_millis(50)),
            Err(_) => Err(mpsc::RecvTimeoutError::Disconnected),
        });
        match got {
            Ok(r) => {
                if let Some(e) = pending {
                    return Err(e);
                }
                let value = r.map_err(py_err)?;
                if let Some(cb) = &progress {
                    let t = total.load(Ordering::Relaxed).max(1);
                    cb.call1(py, (t, t))?;
                }
                return Ok(value);
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(HessError::new_err("the worker thread panicked"));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if let Err(e) = py.check_signals() {
            if pending.is_some() {
                return Err(e);
            }
            stop.store(true, Ordering::Relaxed);
            pending = Some(e);
            continue;
        }
        if let (Some(cb), None) = (&progress, &pending) {
            let now = (done.load(Ordering::Relaxed), total.load(Ordering::Relaxed));
            if told != Some(now) && now.1 > 0 {
                told = Some(now);
                if let Err(e) = cb.call1(py, now) {
                    stop.store(true, Ordering::Relaxed);
                    pending = Some(e);
                }
            }
        }
    }
}

// ---- Inputs ----

/// Deepest nesting of override tables and lists accepted from Python. The deepest preset key is
/// three levels down (`prices.era[0].year`); the conversion recurses once per level, and
/// thousands of levels overflowed the interpreter's thread stack (a segfault, not an error).
pub const MAX_OVERRIDE_DEPTH: usize = 32;

/// The Python containers being converted, outermost first: a dict or list met again while it is
/// still open is a cycle (`d['vehicle'] = d`), refused instead of recursing forever.
struct Open(Vec<usize>);

impl Open {
    /// Enter container `v` at `key`, or the error naming why not.
    fn enter(&mut self, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
        let id = v.as_ptr() as usize;
        if self.0.contains(&id) {
            return Err(input_err(format!(
                "override `{key}`: the value contains itself (a self-referencing dict or list)"
            )));
        }
        if self.0.len() >= MAX_OVERRIDE_DEPTH {
            return Err(input_err(format!(
                "override `{key}`: nested deeper than {MAX_OVERRIDE_DEPTH} levels (preset keys are at most 3 deep)"
            )));
        }
        self.0.push(id);
        Ok(())
    }
}

/// `key` as written in errors, at most 200 characters: a key built from a deep or long input
/// must not turn the message into the input.
fn short_key(key: &str) -> String {
    const MAX: usize = 200;
    match key.char_indices().nth(MAX) {
        Some((i, _)) => format!("{}…", &key[..i]),
        None => key.to_string(),
    }
}

/// A Python override value as TOML (`key` names it in errors).
fn to_toml(key: &str, v: &Bound<'_, PyAny>, open: &mut Open) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract().map_err(|_| {
            input_err(format!(
                "override `{}`: integer out of range",
                short_key(key)
            ))
        })?));
    }
    if let Ok(s) = v.downcast::<PyString>() {
        return Ok(toml::Value::String(s.extract()?));
    }
    if let Ok(d) = v.downcast::<PyDict>() {
        open.enter(&short_key(key), v)?;
        let t = to_table(key, d, open)?;
        open.0.pop();
        return Ok(toml::Value::Table(t));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    // any sequence but a string (a list, tuple, numpy array), copied before converting so a
    // callback cannot change it under the loop
    if let Ok(items) = v.extract::<Vec<Bound<'_, PyAny>>>() {
        open.enter(&short_key(key), v)?;
        let a = items
            .iter()
            .enumerate()
            .map(|(i, x)| to_toml(&format!("{key}[{i}]"), x, open))
            .collect::<PyResult<Vec<_>>>()?;
        open.0.pop();
        return Ok(toml::Value::Array(a));
    }
    Err(input_err(format!(
        "override `{}`: cannot use a {} as a preset value (give a number, string, bool, list or dict)",
        short_key(key),
        v.get_type().name()?
    )))
}

fn to_table(path: &str, d: &Bound<'_, PyDict>, open: &mut Open) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    // a snapshot of the items: a value's `__float__` may change the dict, which would stop
    // an iterator over the live dict with a panic
    for (k, v) in d
        .items()
        .iter()
        .map(|kv| kv.extract::<(Bound<'_, PyAny>, Bound<'_, PyAny>)>())
        .collect::<PyResult<Vec<_>>>()?
    {
        let k: String = k.extract().map_err(|_| {
            input_err(format!(
                "override keys must be strings (in `{}`)",
                short_key(path)
            ))
        })?;
        let key = if path.is_empty() {
            k.clone()
        } else {
            format!("{path}.{k}")
        };
        t.insert(k, to_toml(&key, &v, open)?);
    }
    Ok(t)
}

/// The overrides dict as a TOML table (the whole of it is one container on the open path).
fn overrides_table(d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut open = Open(Vec::new());
    open.enter("overrides", d.as_any())?;
    to_table("", d, &mut open)
}

/// A vehicle preset: the resolved, validated preset and the name or path it was loaded from.
#[pyclass(module = "hess._hess", frozen)]
struct Vehicle {
    preset: hess::config::Preset,
    source: String,
}

#[pymethods]
impl Vehicle {
    /// A built-in preset or a TOML file, with `overrides` (a dict of tables) deep-merged over
    /// its keys before validation.
    #[staticmethod]
    #[pyo3(signature = (name_or_path, overrides=None))]
    fn load(name_or_path: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vehicle> {
        let table = match overrides {
            Some(d) => overrides_table(d)?,
            None => toml::Table::new(),
        };
        let preset = hess::config::Preset::load_with_overrides(name_or_path, &table)
            .map_err(|e| py_err(e.into()))?;
        Ok(Vehicle {
            preset,
            source: name_or_path.to_string(),
        })
    }

    /// A preset from TOML text (named `label` in errors, as a file's path is), with
    /// `overrides` deep-merged over its keys before validation.
    #[staticmethod]
    #[pyo3(signature = (text, label="<string>", overrides=None))]
    fn from_toml_str(
        text: &str,
        label: &str,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Vehicle> {
        let table = match overrides {
            Some(d) => overrides_table(d)?,
            None => toml::Table::new(),
        };
        let preset = hess::config::Preset::from_toml_str_with_overrides(label, text, &table)
            .map_err(|e| py_err(e.into()))?;
        Ok(Vehicle {
            preset,
            source: label.to_string(),
        })
    }

    /// Names of the built-in presets.
    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        hess::config::builtin_names().collect()
    }

    /// Pickling: the resolved preset as TOML (`to_toml`, which loads back to the same preset
    /// bit for bit: `resolved_toml_round_trips_exactly` in host-sim/src/config) and the source.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let f = py.import("hess._hess")?.getattr("_vehicle_from_state")?;
        let args = (self.preset.to_toml_string(), self.source.clone()).into_pyobject(py)?;
        PyTuple::new(py, [f, args.into_any()])
    }

    #[getter]
    fn name(&self) -> &str {
        &self.preset.name
    }

    /// The name or path this vehicle was loaded from.
    #[getter]
    fn source(&self) -> &str {
        &self.source
    }

    #[getter]
    fn description(&self) -> &str {
        &self.preset.description
    }

    #[getter]
    fn default_cycle(&self) -> &str {
        &self.preset.default_cycle
    }

    /// The resolved preset as a dict (`hess presets show --json`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.preset)
    }

    /// The resolved preset as TOML (`hess presets show`).
    fn to_toml(&self) -> String {
        self.preset.to_toml_string()
    }

    fn __repr__(&self) -> String {
        format!("Vehicle({:?})", self.preset.name)
    }
}

/// A validated 1 Hz driving cycle.
#[pyclass(module = "hess._hess", frozen)]
struct Cycle {
    cycle: hess::cycle::Cycle,
}

#[pymethods]
impl Cycle {
    /// A built-in name, else a CSV path (as `--cycle`).
    #[staticmethod]
    fn load(name_or_path: &str) -> PyResult<Cycle> {
        let cycle = hess::cycle::Cycle::load(name_or_path).map_err(|e| py_err(e.into()))?;
        Ok(Cycle { cycle })
    }

    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Cycle> {
        let cycle = hess::cycle::Cycle::builtin(name).map_err(|e| py_err(e.into()))?;
        Ok(Cycle { cycle })
    }

    #[staticmethod]
    fn from_csv(path: PathBuf) -> PyResult<Cycle> {
        let cycle = hess::cycle::Cycle::from_file(&path).map_err(|e| py_err(e.into()))?;
        Ok(Cycle { cycle })
    }

    /// From contiguous float64 arrays (the Python wrapper converts).
    #[staticmethod]
    #[pyo3(signature = (speed_kmh, grade_pct=None, payload_kg=None, name="arrays"))]
    fn from_arrays(
        speed_kmh: numpy::PyReadonlyArray1<'_, f64>,
        grade_pct: Option<numpy::PyReadonlyArray1<'_, f64>>,
        payload_kg: Option<numpy::PyReadonlyArray1<'_, f64>>,
        name: &str,
    ) -> PyResult<Cycle> {
        let speed = speed_kmh.as_slice()?;
        let grade = grade_pct.as_ref().map(|a| a.as_slice()).transpose()?;
        let payload = payload_kg.as_ref().map(|a| a.as_slice()).transpose()?;
        let cycle = hess::cycle::Cycle::from_arrays(name, speed, grade, payload)
            .map_err(|e| py_err(e.into()))?;
        Ok(Cycle { cycle })
    }

    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        hess::cycle::Cycle::builtin_names().to_vec()
    }

    #[getter]
    fn name(&self) -> &str {
        &self.cycle.name
    }

    /// Number of steps (rows − 1): the length of every trace array.
    #[getter]
    fn steps(&self) -> usize {
        self.cycle.steps()
    }

    fn __len__(&self) -> usize {
        self.cycle.time_s.len()
    }

    #[getter]
    fn time_s<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.cycle.time_s.clone().into_pyarray(py)
    }

    #[getter]
    fn speed_kmh<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.cycle.speed_kmh.clone().into_pyarray(py)
    }

    #[getter]
    fn grade_pct<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.cycle.grade_pct.clone().into_pyarray(py)
    }

    /// Payload per row, NaN where the vehicle's default load applies.
    #[getter]
    fn payload_kg<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        let v: Vec<f64> = self
            .cycle
            .payload_kg
            .iter()
            .map(|p| p.unwrap_or(f64::NAN))
            .collect();
        v.into_pyarray(py)
    }

    /// Duration, distance, speeds, stops.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.cycle.stats())
    }

    /// Pickling: the name, the three columns (payload NaN where the default load applies) and
    /// where the cycle came from; unpickled through `Cycle::from_arrays`, whose CSV text keeps
    /// every value's bits (shortest round-trip numbers).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let f = py.import("hess._hess")?.getattr("_cycle_from_state")?;
        let (kind, path) = match &self.cycle.source {
            hess::cycle::CycleSource::BuiltIn => ("builtin", None),
            hess::cycle::CycleSource::Generated => ("generated", None),
            hess::cycle::CycleSource::File(p) => ("file", Some(p.clone())),
        };
        let args = (
            self.cycle.name.clone(),
            self.speed_kmh(py),
            self.grade_pct(py),
            self.payload_kg(py),
            kind,
            path,
        )
            .into_pyobject(py)?;
        PyTuple::new(py, [f, args.into_any()])
    }

    fn __repr__(&self) -> String {
        format!("Cycle({:?}, steps={})", self.cycle.name, self.cycle.steps())
    }
}

/// The inverse of `Vehicle.__reduce__`: the preset from its resolved TOML, validated again.
#[pyfunction]
fn _vehicle_from_state(text: &str, source: String) -> PyResult<Vehicle> {
    let preset = hess::config::Preset::from_toml_str(&format!("pickled vehicle `{source}`"), text)
        .map_err(|e| py_err(e.into()))?;
    Ok(Vehicle { preset, source })
}

/// The inverse of `Cycle.__reduce__`: the arrays validated again as a CSV file is (under a
/// neutral label: a file's name need not be a valid `from_arrays` name), then the name and
/// source put back.
#[pyfunction]
#[pyo3(signature = (name, speed_kmh, grade_pct, payload_kg, kind="generated", path=None))]
fn _cycle_from_state(
    name: String,
    speed_kmh: numpy::PyReadonlyArray1<'_, f64>,
    grade_pct: numpy::PyReadonlyArray1<'_, f64>,
    payload_kg: numpy::PyReadonlyArray1<'_, f64>,
    kind: &str,
    path: Option<PathBuf>,
) -> PyResult<Cycle> {
    use hess::cycle::CycleSource;
    let source = match (kind, path) {
        ("builtin", None) => CycleSource::BuiltIn,
        ("generated", None) => CycleSource::Generated,
        ("file", Some(p)) => CycleSource::File(p),
        (k, _) => return Err(input_err(format!("pickled cycle: unknown source `{k}`"))),
    };
    let mut cycle = hess::cycle::Cycle::from_arrays(
        "pickled",
        speed_kmh.as_slice()?,
        Some(grade_pct.as_slice()?),
        Some(payload_kg.as_slice()?),
    )
    .map_err(|e| py_err(e.into()))?;
    cycle.name = name;
    cycle.source = source;
    Ok(Cycle { cycle })
}

/// The cycle given, else the vehicle's default cycle (as the CLI without `--cycle`).
fn cycle_or_default(v: &Vehicle, c: Option<&Cycle>) -> PyResult<hess::cycle::Cycle> {
    match c {
        Some(c) => Ok(c.cycle.clone()),
        None => hess::cycle::Cycle::load(&v.preset.default_cycle).map_err(|e| py_err(e.into())),
    }
}

fn inputs(
    v: &Vehicle,
    c: Option<&Cycle>,
    sc: Option<&str>,
    era: Option<&str>,
) -> PyResult<hess::sim::scenario::ScenarioInputs> {
    api::inputs(v.preset.clone(), cycle_or_default(v, c)?, sc, era).map_err(py_err)
}

// ---- The commands ----

/// `hess simulate`: (summary, trace or None).
#[pyfunction]
#[pyo3(signature = (vehicle, cycle=None, sc=None, strategy="battery-only", era=None, soc_sc0=0.75, trace=true, allow_foreign_policy=false))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    vehicle: &Vehicle,
    cycle: Option<&Cycle>,
    sc: Option<&str>,
    strategy: &str,
    era: Option<&str>,
    soc_sc0: f64,
    trace: bool,
    allow_foreign_policy: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let inputs = inputs(vehicle, cycle, sc, era)?;
    let foreign = ForeignPolicy::from_flag(allow_foreign_policy);
    let r = py
        .allow_threads(|| api::simulate(&inputs, strategy, soc_sc0, trace, foreign))
        .map_err(py_err)?;
    run_to_py(py, &r.summary, &r, trace)
}

/// `hess dp`: (report, trace or None).
#[pyfunction]
#[pyo3(signature = (vehicle, cycle=None, sc=None, era=None, soc_sc0=0.75, trace=true, progress=None, shortfall="auto"))]
#[allow(clippy::too_many_arguments)]
fn dp<'py>(
    py: Python<'py>,
    vehicle: &Vehicle,
    cycle: Option<&Cycle>,
    sc: Option<&str>,
    era: Option<&str>,
    soc_sc0: f64,
    trace: bool,
    progress: Option<PyObject>,
    shortfall: &str,
) -> PyResult<Bound<'py, PyTuple>> {
    let shortfall: hess::dp::Shortfall = shortfall
        .parse()
        .map_err(|e: String| input_err(format!("shortfall: {e}")))?;
    let inputs = inputs(vehicle, cycle, sc, era)?;
    let (report, run) = run_long(py, progress, move |_| {
        api::dp_with(&inputs, soc_sc0, shortfall, trace)
    })?;
    run_to_py(py, &report, &run, trace)
}

/// `hess compare`: (comparison, [trace per row] or None).
#[pyfunction]
#[pyo3(signature = (vehicle, cycle=None, sc=None, strategies=hess::ems::compare::DEFAULT_STRATEGIES, era=None, soc_sc0=0.75, trace=true, progress=None, allow_foreign_policy=false))]
#[allow(clippy::too_many_arguments)]
fn compare<'py>(
    py: Python<'py>,
    vehicle: &Vehicle,
    cycle: Option<&Cycle>,
    sc: Option<&str>,
    strategies: &str,
    era: Option<&str>,
    soc_sc0: f64,
    trace: bool,
    progress: Option<PyObject>,
    allow_foreign_policy: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let specs = api::parse_strategies(strategies).map_err(py_err)?;
    let inputs = inputs(vehicle, cycle, sc, era)?;
    let foreign = ForeignPolicy::from_flag(allow_foreign_policy);
    let c = run_long(py, progress, move |_| {
        api::compare(&inputs, &specs, soc_sc0, trace, foreign)
    })?;
    let traces = if trace {
        let items = c
            .runs
            .iter()
            .map(|r| trace_to_py(py, &r.trace))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)?.into_any()
    } else {
        py.None().into_bound(py)
    };
    PyTuple::new(py, [to_py(py, &c)?, traces])
}

/// `hess sil`: (summary, trace or None, controller stats).
#[pyfunction]
#[pyo3(signature = (vehicle, weights, cycle=None, sc=None, era=None, path="f32", soc_sc0=0.75, trace=true, allow_foreign_policy=false))]
#[allow(clippy::too_many_arguments)]
fn sil<'py>(
    py: Python<'py>,
    vehicle: &Vehicle,
    weights: PathBuf,
    cycle: Option<&Cycle>,
    sc: Option<&str>,
    era: Option<&str>,
    path: &str,
    soc_sc0: f64,
    trace: bool,
    allow_foreign_policy: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let path = match path {
        "f32" => controller::Path::F32,
        "int" => controller::Path::Int,
        other => return Err(input_err(format!("--path {other}: must be `f32` or `int`"))),
    };
    let cycle = cycle_or_default(vehicle, cycle)?;
    let preset = vehicle.preset.clone();
    let (r, stats) = py
        .allow_threads(|| {
            api::sil(
                preset,
                cycle,
                &vehicle.source,
                sc,
                era,
                &weights,
                path,
                soc_sc0,
                trace,
                ForeignPolicy::from_flag(allow_foreign_policy),
            )
        })
        .map_err(py_err)?;
    let t = run_to_py(py, &r.summary, &r, trace)?;
    PyTuple::new(py, [t.get_item(0)?, t.get_item(1)?, to_py(py, &stats)?])
}

/// `hess size --vehicle`: the scenario result (the CLI prints a one-element list of it).
#[pyfunction]
#[pyo3(signature = (vehicle, cycle=None, out="results/size".into(), rule=hess::sizing::sweep::DEFAULT_RULE, era=None, fresh=false, progress=None))]
#[allow(clippy::too_many_arguments)]
fn size<'py>(
    py: Python<'py>,
    vehicle: &Vehicle,
    cycle: Option<&Cycle>,
    out: PathBuf,
    rule: &str,
    era: Option<&str>,
    fresh: bool,
    progress: Option<PyObject>,
) -> PyResult<Bound<'py, PyAny>> {
    let opts = hess::sizing::sweep::SizeOptions {
        out_dir: out,
        rule: api::parse_rule(rule).map_err(py_err)?,
        era: era.map(str::to_string),
        fresh,
        progress: false,
    };
    let inputs = inputs(vehicle, cycle, None, era)?;
    let r = run_long(py, progress, move |hook| api::size(inputs, &opts, &hook))?;
    to_py(py, &r)
}

/// `hess feasibility --vehicle`: the report.
#[pyfunction]
#[pyo3(signature = (vehicle, cycle=None, sc=None, era="all", ems=None, policies=None, sizes="paper", size_dir="results/size".into(), progress=None, allow_foreign_policy=false))]
#[allow(clippy::too_many_arguments)]
fn feasibility<'py>(
    py: Python<'py>,
    vehicle: &Vehicle,
    cycle: Option<&Cycle>,
    sc: Option<&str>,
    era: &str,
    ems: Option<&str>,
    policies: Option<PathBuf>,
    sizes: &str,
    size_dir: PathBuf,
    progress: Option<PyObject>,
    allow_foreign_policy: bool,
) -> PyResult<Bound<'py, PyAny>> {
    use hess::feasibility::{Options, Sizes};
    let sizes = match sizes {
        "paper" => Sizes::Paper,
        "selected" => Sizes::Selected {
            store: size_dir,
            progress: false,
        },
        other => {
            return Err(input_err(format!(
                "--sizes {other}: must be `paper` or `selected`"
            )))
        }
    };
    let opts = Options {
        era: Some(era.to_string()),
        ems: api::ems_choice(ems, policies.as_deref()).map_err(py_err)?,
        foreign: ForeignPolicy::from_flag(allow_foreign_policy),
        breakeven: true,
    };
    let inputs = inputs(vehicle, cycle, sc, None)?;
    let r = run_long(py, progress, move |hook| {
        api::feasibility(inputs, &sizes, &opts, &hook)
    })?;
    to_py(py, &r)
}

/// `hess study run FILE --out DIR [--shard K/N]`: the run report. Without a shard, the Slurm
/// and Kubernetes variables of the environment decide, as on the command line.
#[pyfunction]
#[pyo3(signature = (file, out, shard=None, shards=None, progress=None))]
fn study_run<'py>(
    py: Python<'py>,
    file: PathBuf,
    out: PathBuf,
    shard: Option<String>,
    shards: Option<usize>,
    progress: Option<PyObject>,
) -> PyResult<Bound<'py, PyAny>> {
    let r = run_long(py, progress, move |hook| {
        api::study_run(
            &file,
            &out,
            shard.as_deref(),
            shards,
            &|k| std::env::var(k).ok(),
            false,
            &hook,
        )
    })?;
    to_py(py, &r)
}

/// `hess study merge DIR [--out REPORT]`.
#[pyfunction]
#[pyo3(signature = (dir, out=None, shards=None))]
fn study_merge<'py>(
    py: Python<'py>,
    dir: PathBuf,
    out: Option<PathBuf>,
    shards: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let r = py
        .allow_threads(|| api::study_merge(&dir, out.as_deref(), shards))
        .map_err(py_err)?;
    to_py(py, &r)
}

/// Time `n` calls of the Rust `api::simulate` (inputs built from the objects each time, as the
/// Python call does) in this process: the reference of the binding's overhead benchmark.
/// Returns seconds per call.
#[pyfunction]
#[pyo3(signature = (vehicle, cycle, n, trace=true))]
fn _bench_simulate_rust(
    py: Python<'_>,
    vehicle: &Vehicle,
    cycle: &Cycle,
    n: usize,
    trace: bool,
) -> PyResult<f64> {
    let (preset, c) = (vehicle.preset.clone(), cycle.cycle.clone());
    py.allow_threads(|| {
        let t0 = Instant::now();
        // Each result lives until the next one is made, as `r = hess.simulate(...)` in a Python
        // loop: dropping it first would let malloc hand the trace's pages back to the system on
        // every call and time page faults instead of the simulator.
        let mut last = None;
        for _ in 0..n {
            let i = api::inputs(preset.clone(), c.clone(), None, None)?;
            let r = api::simulate(&i, "battery-only", 0.75, trace, ForeignPolicy::Refuse)?;
            last = Some(std::hint::black_box(r));
        }
        let per_call = t0.elapsed().as_secs_f64() / n.max(1) as f64;
        drop(last);
        Ok(per_call)
    })
    .map_err(py_err)
}

/// The library's version (the CLI's `hess --version`).
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _hess(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("HessError", py.get_type::<HessError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("InfeasibleError", py.get_type::<InfeasibleError>())?;
    m.add("__version__", version())?;
    m.add("DEFAULT_RULE", hess::sizing::sweep::DEFAULT_RULE)?;
    m.add("DEFAULT_STRATEGIES", hess::ems::compare::DEFAULT_STRATEGIES)?;
    m.add("BUILTIN_POLICIES", hess::io::policies::builtin_names())?;
    m.add_class::<Vehicle>()?;
    m.add_class::<Cycle>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(dp, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(sil, m)?)?;
    m.add_function(wrap_pyfunction!(size, m)?)?;
    m.add_function(wrap_pyfunction!(feasibility, m)?)?;
    m.add_function(wrap_pyfunction!(study_run, m)?)?;
    m.add_function(wrap_pyfunction!(study_merge, m)?)?;
    m.add_function(wrap_pyfunction!(_bench_simulate_rust, m)?)?;
    m.add_function(wrap_pyfunction!(_vehicle_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(_cycle_from_state, m)?)?;
    Ok(())
}
