//! Driving cycles (MODEL.md §1, §14): 1 Hz speed tables with optional road grade and payload,
//! the built-in set embedded in the binary, strict validation with `file:line` errors, and the
//! per-step kinematics every plant model uses.

pub mod mine;
pub mod spectrum;
pub mod split;
pub mod synth;
pub mod tempo;

use std::path::{Path, PathBuf};

/// Time step of every cycle, `Ts` (MODEL.md §1: cycles are 1 Hz tables).
pub const STEP_S: f64 = 1.0;
/// Most data rows a cycle may have (about 11.6 days at 1 Hz); more is treated as a broken file
/// rather than risking an out-of-memory abort.
pub const MAX_ROWS: usize = 1_000_000;
/// Largest cycle file read from disk: [`MAX_ROWS`] rows of `time,speed,grade,payload` at up to
/// 64 bytes a row (a full-precision row such as `999999,123.4567890123,-12.345678901,12345.678`
/// is under 50). The limit stops a stray multi-gigabyte file or `/dev/zero` from being read
/// into memory.
pub const MAX_FILE_BYTES: u64 = 64 * 1024 * 1024;
/// Longest piece of a file quoted in an error message, in characters; a longer one is cut and
/// its full length given.
const MAX_EXCERPT_CHARS: usize = 80;
/// Sanity limit on speed; anything faster is a unit or transcription error.
pub const MAX_SPEED_KMH: f64 = 500.0;
/// |grade| limit of MODEL.md §1.
pub const MAX_GRADE_PCT: f64 = 40.0;
/// Sanity limit on payload (1000 t, about twice the largest mining truck's).
pub const MAX_PAYLOAD_KG: f64 = 1.0e6;

const HEADER_HINT: &str = "time_s,speed_kmh[,grade_pct][,payload_kg]";

/// A validated 1 Hz driving cycle. Row `k` is at `time_s[k] == k`; there are `steps() = rows − 1`
/// steps, and step `k` uses `grade_pct[k]` and `payload_kg[k]` (MODEL.md §1).
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    pub name: String,
    pub source: CycleSource,
    pub time_s: Vec<f64>,
    pub speed_kmh: Vec<f64>,
    /// Road grade in %; all 0 when the file has no `grade_pct` column.
    pub grade_pct: Vec<f64>,
    /// Payload carried during the step that starts at this row; `None` when the file has no
    /// `payload_kg` column or the cell is empty (the vehicle's default load applies).
    pub payload_kg: Vec<Option<f64>>,
}

/// Where a cycle came from.
#[derive(Debug, Clone, PartialEq)]
pub enum CycleSource {
    BuiltIn,
    File(PathBuf),
    Generated,
}

/// A bad cycle: every variant names the file (or built-in name) and, where the problem is in a
/// particular row, its 1-based line number, formatted `label:line: message`.
#[derive(thiserror::Error, Debug)]
pub enum CycleError {
    /// Unreadable, too large (over [`MAX_FILE_BYTES`]) or not UTF-8.
    #[error(transparent)]
    Read(#[from] crate::io::ReadError),
    #[error("{label}:1: empty file; expected the header `{HEADER_HINT}` and at least 2 rows")]
    Empty { label: String },
    /// A cycle name that cannot become part of a result path (see [`crate::io::names`]).
    #[error(transparent)]
    Name(#[from] crate::io::UnsafeName),
    #[error("{label}:{line}: bad header: {message}; expected `{HEADER_HINT}`")]
    Header {
        label: String,
        line: u64,
        message: String,
    },
    #[error("{label}:{line}: unreadable CSV: {message}")]
    Syntax {
        label: String,
        line: u64,
        message: String,
    },
    /// `hint` is empty or a sentence starting with "; " (e.g. the extra fields are empty).
    #[error("{label}:{line}: row has {found} fields, the header has {expected}{hint}")]
    ColumnCount {
        label: String,
        line: u64,
        expected: usize,
        found: usize,
        hint: String,
    },
    /// `text` is the cell as written, quoted (cut to `MAX_EXCERPT_CHARS`); `hint` as for
    /// `ColumnCount`.
    #[error("{label}:{line}: {column}: cannot read {text} as a number{hint}")]
    Number {
        label: String,
        line: u64,
        column: &'static str,
        text: String,
        hint: String,
    },
    #[error("{label}:{line}: {column} {message}")]
    Value {
        label: String,
        line: u64,
        column: &'static str,
        message: String,
    },
    /// `found` is the cell as written (cut to `MAX_EXCERPT_CHARS`).
    #[error(
        "{label}:{line}: time_s is {found} but {expected} was expected: times must start at 0 and rise by exactly 1 s"
    )]
    Time {
        label: String,
        line: u64,
        found: String,
        expected: usize,
    },
    #[error("{label}:{line}: only {rows} data row(s); a cycle needs at least 2")]
    TooFewRows {
        label: String,
        line: u64,
        rows: usize,
    },
    #[error("{label}:{line}: more than {max} data rows; this is not a plausible cycle")]
    TooManyRows {
        label: String,
        line: u64,
        max: usize,
    },
    #[error("unknown built-in cycle '{name}'; built-in cycles: {known}")]
    UnknownBuiltin { name: String, known: String },
    #[error("'{name}' is neither a built-in cycle ({known}) nor an existing file")]
    NotFound { name: String, known: String },
    /// A `hess cycle synth` input that cannot give a cycle; `flag` is the command-line flag
    /// (`--like`, `--duration`) the problem belongs to.
    #[error("{flag}: {message}")]
    Synth { flag: &'static str, message: String },
    #[error("mine generator: {field} = {}: {reason}", short_number(*.value))]
    MineParam {
        field: &'static str,
        value: f64,
        reason: String,
    },
}

/// Per-step kinematics of MODEL.md §1 for step `k` (from `t_k` to `t_{k+1}`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepKinematics {
    /// v̄_k = (v_k + v_{k+1}) / 2, m/s.
    pub v_mean_ms: f64,
    /// a_k = (v_{k+1} − v_k) / Ts, m/s².
    pub accel_ms2: f64,
    /// θ_k = atan(grade_pct_k / 100), rad.
    pub grade_rad: f64,
    /// payload_kg of row k, if the cycle gives one.
    pub payload_kg: Option<f64>,
}

/// Summary figures of a cycle, computed as `cycles/SOURCES.md` describes.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CycleStats {
    /// t_N − t_0.
    pub duration_s: f64,
    /// Σ v̄_k·Ts (MODEL.md §1), km.
    pub distance_km: f64,
    pub max_speed_kmh: f64,
    /// distance / duration, stops included.
    pub mean_speed_kmh: f64,
    /// Idle time: the number of samples at 0 km/h whose neighbours (the one or two that exist) are
    /// also at 0, times Ts. This is the definition behind CLTC-P's published 398 s (22.11 %);
    /// counting steps with v̄ = 0 instead would give 408 s.
    pub stop_time_s: f64,
    /// Number of idle periods: maximal runs of idle samples as defined for `stop_time_s`
    /// (12 for CLTC-P, as published).
    pub stop_count: usize,
    /// N = rows − 1.
    pub steps: usize,
}

/// Built-in cycles: (name, embedded CSV, one-line description with its provenance status).
const BUILTINS: &[(&str, &str, &str)] = &[
    (
        "cltc_p",
        include_str!("../../../cycles/cltc_p.csv"),
        "CLTC-P (GB/T 38146.1-2019), published trace",
    ),
    (
        "wltc_3b",
        include_str!("../../../cycles/wltc_3b.csv"),
        "WLTC class 3b, published trace",
    ),
    (
        "china_city_bus",
        include_str!("../../../cycles/china_city_bus.csv"),
        "China typical city-bus cycle (CCBC); stand-in for CHTC-B, not CHTC-B",
    ),
    (
        "chtc_ht",
        include_str!("../../../cycles/chtc_ht.csv"),
        "CHTC-HT (heavy trucks), unverified transcription; stand-in for CHTC-D",
    ),
    (
        "chtc_lt",
        include_str!("../../../cycles/chtc_lt.csv"),
        "CHTC-LT (light trucks), unverified transcription",
    ),
    (
        "mine_uphill",
        include_str!("../../../cycles/mine_uphill.csv"),
        "synthetic mine cycle, loaded uphill (MODEL.md §14)",
    ),
    (
        "mine_downhill",
        include_str!("../../../cycles/mine_downhill.csv"),
        "synthetic mine cycle, loaded downhill (MODEL.md §14)",
    ),
    (
        "udds",
        include_str!("../../../cycles/udds.csv"),
        "EPA UDDS (FTP-72)",
    ),
    (
        "hwfet",
        include_str!("../../../cycles/hwfet.csv"),
        "EPA HWFET",
    ),
    ("nedc", include_str!("../../../cycles/nedc.csv"), "NEDC"),
    (
        "manhattan",
        include_str!("../../../cycles/manhattan.csv"),
        "Manhattan bus cycle (WVU)",
    ),
    (
        "ny_bus",
        include_str!("../../../cycles/ny_bus.csv"),
        "New York bus cycle (WVU)",
    ),
];

const BUILTIN_NAMES: &[&str] = &[
    "cltc_p",
    "wltc_3b",
    "china_city_bus",
    "chtc_ht",
    "chtc_lt",
    "mine_uphill",
    "mine_downhill",
    "udds",
    "hwfet",
    "nedc",
    "manhattan",
    "ny_bus",
];

fn known_list() -> String {
    BUILTIN_NAMES.join(", ")
}

/// The columns a cycle file may have.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Column {
    Time,
    Speed,
    Grade,
    Payload,
}

impl Column {
    fn name(self) -> &'static str {
        match self {
            Column::Time => "time_s",
            Column::Speed => "speed_kmh",
            Column::Grade => "grade_pct",
            Column::Payload => "payload_kg",
        }
    }
    const ALL: [Column; 4] = [Column::Time, Column::Speed, Column::Grade, Column::Payload];

    fn from_name(s: &str) -> Option<Column> {
        Column::ALL.into_iter().find(|c| c.name() == s)
    }

    /// The column an unknown header name probably means, and why: the right name in another
    /// case (`Time_s`), or without its unit (`speed`).
    fn suggest(s: &str) -> Option<(&'static str, &'static str)> {
        let lower = s.to_lowercase();
        Column::ALL.into_iter().find_map(|c| {
            let name = c.name();
            if lower == name {
                Some((name, "names are lower case"))
            } else if name.split('_').next() == Some(lower.as_str()) {
                Some((name, "the unit is part of the name"))
            } else {
                None
            }
        })
    }
}

/// `s` as a message shows it: control characters escaped (a quoted field may hold newlines),
/// cut to [`MAX_EXCERPT_CHARS`] characters with "…" if longer.
fn cut(s: &str) -> String {
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i == MAX_EXCERPT_CHARS {
            out.push('…');
            break;
        }
        if ch.is_control() {
            out.extend(ch.escape_default());
        } else {
            out.push(ch);
        }
    }
    out
}

/// [`cut`] in single quotes, followed by the full length if it was cut.
fn quoted(s: &str) -> String {
    if s.chars().count() > MAX_EXCERPT_CHARS {
        format!("'{}' ({} bytes)", cut(s), s.len())
    } else {
        format!("'{}'", cut(s))
    }
}

/// "; …" when a field spans several lines, which only an unbalanced `"` does in practice.
fn multiline_hint(field: &str) -> String {
    let lines = field.lines().count();
    if lines > 1 {
        format!("; the field runs over {lines} lines: an unbalanced '\"'?")
    } else {
        String::new()
    }
}

/// Why a cell is not a number, when the reason is a common one.
fn number_hint(text: &str) -> String {
    let multi = multiline_hint(text);
    if !multi.is_empty() {
        return multi;
    }
    let decimal_comma = text.matches(',').count() == 1
        && !text.starts_with(',')
        && !text.ends_with(',')
        && text.replace(',', ".").parse::<f64>().is_ok();
    if decimal_comma {
        "; a decimal comma? hess needs '.' decimals".into()
    } else {
        String::new()
    }
}

/// A header that is one field holding `;` or tabs is a file written with another separator
/// (European Excel writes `;` and decimal commas); say so rather than "unknown column".
fn foreign_format(fields: &[&str], text: &str, header_line: u64) -> Option<String> {
    let sep = if fields.iter().any(|f| f.contains(';')) {
        ';'
    } else if fields.iter().any(|f| f.contains('\t')) {
        '\t'
    } else {
        return None;
    };
    let looks_numeric = |f: &str| {
        let f = f.trim();
        !f.is_empty()
            && f.chars().all(|c| c.is_ascii_digit() || "+-,eE".contains(c))
            && f.replace(',', ".").parse::<f64>().is_ok()
    };
    let decimal_commas = text
        .lines()
        .skip(usize::try_from(header_line).unwrap_or(1))
        .take(100)
        .any(|l| l.split(sep).any(|f| f.contains(',') && looks_numeric(f)));
    let name = if sep == ';' { "';'" } else { "tab" };
    Some(format!(
        "looks like a {name}-separated file{}; hess needs ',' separators and '.' decimals",
        if decimal_commas {
            " with decimal commas"
        } else {
            ""
        }
    ))
}

/// A number for an error message: as Rust prints it when that is short, else in `e` notation
/// (Display of 1e308 has 309 digits).
fn short_number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-6..1e16).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

impl Cycle {
    /// Names of the built-in cycles, in a stable order.
    pub fn builtin_names() -> &'static [&'static str] {
        BUILTIN_NAMES
    }

    /// One-line description of a built-in cycle, saying honestly whether it is a published
    /// trace, a stand-in or synthetic (`cycles/SOURCES.md`, MODEL.md §14).
    pub fn builtin_description(name: &str) -> Option<&'static str> {
        BUILTINS.iter().find(|b| b.0 == name).map(|b| b.2)
    }

    /// A built-in cycle, parsed from the CSV embedded at build time.
    pub fn builtin(name: &str) -> Result<Cycle, CycleError> {
        let (_, text, _) =
            BUILTINS
                .iter()
                .find(|b| b.0 == name)
                .ok_or_else(|| CycleError::UnknownBuiltin {
                    name: name.to_string(),
                    known: known_list(),
                })?;
        let mut c = Cycle::from_csv_str(&format!("{name} (built-in)"), text, CycleSource::BuiltIn)?;
        c.name = name.to_string();
        Ok(c)
    }

    /// A built-in name, else a path to a CSV file. A built-in name wins over a file of the same
    /// name in the working directory (write `./cltc_p` to get the file).
    pub fn load(name_or_path: &str) -> Result<Cycle, CycleError> {
        if BUILTIN_NAMES.contains(&name_or_path) {
            return Cycle::builtin(name_or_path);
        }
        let path = Path::new(name_or_path);
        let looks_like_path = name_or_path.contains(['/', '\\', '.']);
        if !path.exists() && !looks_like_path {
            return Err(CycleError::NotFound {
                name: name_or_path.to_string(),
                known: known_list(),
            });
        }
        Cycle::from_file(path)
    }

    /// Reads and validates a cycle file. Refuses files over [`MAX_FILE_BYTES`] without reading
    /// them whole.
    pub fn from_file(path: &Path) -> Result<Cycle, CycleError> {
        let label = path.display().to_string();
        let text = crate::io::read_capped_text(path, MAX_FILE_BYTES, "cycle file")?;
        let mut c = Cycle::from_csv_str(&label, &text, CycleSource::File(path.to_path_buf()))?;
        if let Some(stem) = path.file_stem() {
            c.name = stem.to_string_lossy().into_owned();
        }
        Ok(c)
    }

    /// A cycle from 1 Hz arrays (row k at t = k s), validated exactly as a CSV file is: the
    /// arrays are written as the CSV text [`Cycle::from_csv_str`] reads (shortest round-trip
    /// numbers, so the values are the same bits), hence the same checks and messages, with
    /// `label:line` where line = row + 2. `grade_pct` None: flat; `payload_kg` None, or a NaN
    /// element: the vehicle's default load for that step (an empty CSV cell).
    pub fn from_arrays(
        name: &str,
        speed_kmh: &[f64],
        grade_pct: Option<&[f64]>,
        payload_kg: Option<&[f64]>,
    ) -> Result<Cycle, CycleError> {
        use std::fmt::Write;
        // the name becomes part of the sweep store's path (`OUT/<vehicle>_<cycle>_<era>`)
        crate::io::check_component(name, "cycle name")?;
        let n = speed_kmh.len();
        for (column, len) in [
            ("grade_pct", grade_pct.map(<[f64]>::len)),
            ("payload_kg", payload_kg.map(<[f64]>::len)),
        ] {
            if let Some(len) = len.filter(|&l| l != n) {
                return Err(CycleError::Syntax {
                    label: name.to_string(),
                    line: 1,
                    message: format!("{column} has {len} values, speed_kmh has {n}"),
                });
            }
        }
        let mut text = String::with_capacity(24 * n + 40);
        text.push_str("time_s,speed_kmh");
        if grade_pct.is_some() {
            text.push_str(",grade_pct");
        }
        if payload_kg.is_some() {
            text.push_str(",payload_kg");
        }
        text.push('\n');
        for (k, v) in speed_kmh.iter().enumerate() {
            let _ = write!(text, "{k},{v}");
            if let Some(g) = grade_pct {
                let _ = write!(text, ",{}", g[k]);
            }
            if let Some(p) = payload_kg {
                text.push(',');
                if !p[k].is_nan() {
                    let _ = write!(text, "{}", p[k]);
                }
            }
            text.push('\n');
        }
        let mut c = Cycle::from_csv_str(name, &text, CycleSource::Generated)?;
        c.name = name.to_string();
        Ok(c)
    }

    /// Parses and validates cycle CSV text (MODEL.md §1). `label` names the text in errors
    /// (normally the file path). Header columns may come in any order; `time_s` and `speed_kmh`
    /// are required, `grade_pct` and `payload_kg` optional, anything else is an error. An empty
    /// `payload_kg` cell means "the vehicle's default load" for that step.
    pub fn from_csv_str(label: &str, text: &str, source: CycleSource) -> Result<Cycle, CycleError> {
        Cycle::parse_csv(label, text, source, MAX_ROWS)
    }

    /// [`Cycle::from_csv_str`] with the row limit as a parameter, so tests can check the limit
    /// without building a million-row text.
    fn parse_csv(
        label: &str,
        text: &str,
        source: CycleSource,
        max_rows: usize,
    ) -> Result<Cycle, CycleError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let mut records = reader.records();
        let label_s = label.to_string();
        // With `flexible` and `&str` input the csv crate has little left to reject, but
        // whatever it does reject is reported with its line, not unwrapped.
        let csv_err = |e: csv::Error| CycleError::Syntax {
            label: label_s.clone(),
            line: e.position().map(|p| p.line()).unwrap_or(0),
            message: e.to_string(),
        };

        // Header.
        let header = match records.next() {
            None => {
                return Err(CycleError::Empty {
                    label: label.to_string(),
                })
            }
            Some(r) => r.map_err(csv_err)?,
        };
        let header_line = header.position().map(|p| p.line()).unwrap_or(1);
        let herr = |message: String| CycleError::Header {
            label: label.to_string(),
            line: header_line,
            message,
        };
        let fields: Vec<&str> = header.iter().collect();
        if let Some(message) = foreign_format(&fields, text, header_line) {
            return Err(herr(message));
        }
        let mut columns = Vec::with_capacity(header.len());
        for (i, &field) in fields.iter().enumerate() {
            let Some(col) = Column::from_name(field) else {
                if field.parse::<f64>().is_ok() {
                    return Err(herr(format!(
                        "the first line is data ({}), not a header",
                        quoted(&fields.join(","))
                    )));
                }
                if field.is_empty() {
                    return Err(herr(if fields[i..].iter().all(|f| f.is_empty()) {
                        "the header ends with an empty column (a trailing ','); remove it".into()
                    } else {
                        format!("column {} has no name", i + 1)
                    }));
                }
                return Err(herr(format!(
                    "unknown column {}{}{}",
                    quoted(field),
                    Column::suggest(field)
                        .map(|(name, why)| format!(" (did you mean '{name}'? {why})"))
                        .unwrap_or_default(),
                    multiline_hint(field)
                )));
            };
            if columns.contains(&col) {
                return Err(herr(format!("column '{field}' appears twice")));
            }
            columns.push(col);
        }
        for required in [Column::Time, Column::Speed] {
            if !columns.contains(&required) {
                return Err(herr(format!("missing column '{}'", required.name())));
            }
        }
        let has_payload = columns.contains(&Column::Payload);

        let mut cycle = Cycle {
            name: label.to_string(),
            source,
            time_s: Vec::new(),
            speed_kmh: Vec::new(),
            grade_pct: Vec::new(),
            payload_kg: Vec::new(),
        };
        let mut last_line = header_line;
        for record in records {
            let record = record.map_err(csv_err)?;
            let line = record.position().map(|p| p.line()).unwrap_or(last_line + 1);
            last_line = line;
            let row = cycle.time_s.len();
            if row >= max_rows {
                return Err(CycleError::TooManyRows {
                    label: label.to_string(),
                    line,
                    max: max_rows,
                });
            }
            if record.len() != columns.len() {
                let extra_empty = record.len() > columns.len()
                    && record.iter().skip(columns.len()).all(str::is_empty);
                return Err(CycleError::ColumnCount {
                    label: label.to_string(),
                    line,
                    expected: columns.len(),
                    found: record.len(),
                    hint: if extra_empty {
                        "; the extra fields are empty (a trailing ',' at the end of the row?)"
                            .into()
                    } else {
                        String::new()
                    },
                });
            }
            let value_err = |column: Column, message: String| CycleError::Value {
                label: label.to_string(),
                line,
                column: column.name(),
                message,
            };
            let mut grade = 0.0;
            let mut payload = None;
            let mut speed = 0.0;
            for (&col, text) in columns.iter().zip(record.iter()) {
                if col == Column::Payload && text.is_empty() {
                    continue;
                }
                let x: f64 = text.parse().map_err(|_| CycleError::Number {
                    label: label.to_string(),
                    line,
                    column: col.name(),
                    text: quoted(text),
                    hint: number_hint(text),
                })?;
                // Values are quoted as written: Display of 1e308 would print 309 digits.
                let shown = cut(text);
                if x.is_nan() {
                    return Err(value_err(col, "is NaN".into()));
                }
                if x.is_infinite() {
                    return Err(value_err(col, format!("is {x}")));
                }
                // Normalise −0 to 0 so it never prints as "-0".
                let x = x + 0.0;
                match col {
                    Column::Time => {
                        if x != row as f64 {
                            return Err(CycleError::Time {
                                label: label.to_string(),
                                line,
                                found: shown,
                                expected: row,
                            });
                        }
                    }
                    Column::Speed => {
                        if x < 0.0 {
                            return Err(value_err(col, format!("= {shown} is negative")));
                        }
                        if x > MAX_SPEED_KMH {
                            return Err(value_err(
                                col,
                                format!(
                                    "= {shown} exceeds the sanity limit of {MAX_SPEED_KMH} km/h"
                                ),
                            ));
                        }
                        speed = x;
                    }
                    Column::Grade => {
                        if x.abs() > MAX_GRADE_PCT {
                            return Err(value_err(
                                col,
                                format!("= {shown}: |grade| must be at most {MAX_GRADE_PCT} %"),
                            ));
                        }
                        grade = x;
                    }
                    Column::Payload => {
                        if x < 0.0 {
                            return Err(value_err(col, format!("= {shown} is negative")));
                        }
                        if x > MAX_PAYLOAD_KG {
                            return Err(value_err(
                                col,
                                format!(
                                    "= {shown} exceeds the sanity limit of {MAX_PAYLOAD_KG} kg"
                                ),
                            ));
                        }
                        payload = Some(x);
                    }
                }
            }
            cycle.time_s.push(row as f64);
            cycle.speed_kmh.push(speed);
            cycle.grade_pct.push(grade);
            cycle
                .payload_kg
                .push(if has_payload { payload } else { None });
        }
        if cycle.time_s.len() < 2 {
            return Err(CycleError::TooFewRows {
                label: label.to_string(),
                line: last_line + 1,
                rows: cycle.time_s.len(),
            });
        }
        Ok(cycle)
    }

    /// Number of steps, N = rows − 1.
    pub fn steps(&self) -> usize {
        self.time_s.len().saturating_sub(1)
    }

    /// MODEL.md §1 per-step kinematics: v̄_k = (v_k + v_{k+1})/2, a_k = (v_{k+1} − v_k)/Ts,
    /// θ_k = atan(grade_pct_k/100), and the payload of row k.
    ///
    /// # Panics
    /// If `k >= self.steps()` (a caller bug, not bad input: validated cycles have ≥ 1 step).
    pub fn step_kinematics(&self, k: usize) -> StepKinematics {
        let v0_ms = self.speed_kmh[k] / 3.6;
        let v1_ms = self.speed_kmh[k + 1] / 3.6;
        StepKinematics {
            v_mean_ms: 0.5 * (v0_ms + v1_ms),
            accel_ms2: (v1_ms - v0_ms) / STEP_S,
            grade_rad: (self.grade_pct[k] / 100.0).atan(),
            payload_kg: self.payload_kg[k],
        }
    }

    /// The kinematics of every step, in order.
    pub fn kinematics(&self) -> impl Iterator<Item = StepKinematics> + '_ {
        (0..self.steps()).map(|k| self.step_kinematics(k))
    }

    /// Duration, distance (Σ v̄·Ts), max and mean speed, idle time and count.
    pub fn stats(&self) -> CycleStats {
        let steps = self.steps();
        let duration_s = steps as f64 * STEP_S;
        let distance_m: f64 = self.kinematics().map(|s| s.v_mean_ms * STEP_S).sum();
        let distance_km = distance_m / 1000.0;
        let max_speed_kmh = self.speed_kmh.iter().copied().fold(0.0, f64::max);
        let mean_speed_kmh = if duration_s > 0.0 {
            distance_km / (duration_s / 3600.0)
        } else {
            0.0
        };
        let v = &self.speed_kmh;
        let idle = |i: usize| {
            v[i] == 0.0 && (i == 0 || v[i - 1] == 0.0) && (i + 1 == v.len() || v[i + 1] == 0.0)
        };
        let mut idle_samples = 0usize;
        let mut stop_count = 0usize;
        let mut previous_idle = false;
        for i in 0..v.len() {
            let now = idle(i);
            if now {
                idle_samples += 1;
                if !previous_idle {
                    stop_count += 1;
                }
            }
            previous_idle = now;
        }
        CycleStats {
            duration_s,
            distance_km,
            max_speed_kmh,
            mean_speed_kmh,
            stop_time_s: idle_samples as f64 * STEP_S,
            stop_count,
            steps,
        }
    }

    /// The cycle as CSV that [`Cycle::from_csv_str`] reads back to an equal cycle. Numbers are
    /// written in Rust's shortest round-trip form, so the built-in non-mine files are reproduced
    /// byte for byte. `grade_pct` is written only if some grade is non-zero, `payload_kg` only if
    /// some row has a payload (empty cells for `None`).
    pub fn to_csv_string(&self) -> String {
        let with_grade = self.grade_pct.iter().any(|&g| g != 0.0);
        let with_payload = self.payload_kg.iter().any(Option::is_some);
        let mut out = String::with_capacity(16 * self.time_s.len() + 40);
        out.push_str("time_s,speed_kmh");
        if with_grade {
            out.push_str(",grade_pct");
        }
        if with_payload {
            out.push_str(",payload_kg");
        }
        out.push('\n');
        for i in 0..self.time_s.len() {
            use std::fmt::Write;
            let _ = write!(out, "{},{}", self.time_s[i], self.speed_kmh[i]);
            if with_grade {
                let _ = write!(out, ",{}", self.grade_pct[i]);
            }
            if with_payload {
                out.push(',');
                if let Some(p) = self.payload_kg[i] {
                    let _ = write!(out, "{p}");
                }
            }
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_arrays_is_the_csv_of_the_same_values() {
        let c = Cycle::builtin("mine_uphill").unwrap();
        let p: Vec<f64> = c.payload_kg.iter().map(|x| x.unwrap_or(f64::NAN)).collect();
        let a = Cycle::from_arrays("m", &c.speed_kmh, Some(&c.grade_pct), Some(&p)).unwrap();
        assert_eq!(
            (&a.time_s, &a.speed_kmh, &a.grade_pct, &a.payload_kg),
            (&c.time_s, &c.speed_kmh, &c.grade_pct, &c.payload_kg)
        );
        let e = Cycle::from_arrays("m", &[0.0, -1.0], None, None).unwrap_err();
        assert!(e.to_string().starts_with("m:3: "), "{e}");
        let e = Cycle::from_arrays("m", &[0.0, 1.0], Some(&[0.0]), None).unwrap_err();
        assert!(e.to_string().contains("grade_pct has 1 values"), "{e}");
    }

    /// (name, duration s, distance km, max km/h, mean km/h) from the summary table of
    /// `cycles/SOURCES.md`, with the number of decimals the table gives.
    const SOURCES_TABLE: &[(&str, f64, f64, f64, f64)] = &[
        ("cltc_p", 1800.0, 14.480, 114.00, 28.96),
        ("wltc_3b", 1800.0, 23.266, 131.30, 46.53),
        ("chtc_lt", 1652.0, 15.885, 97.00, 34.62),
        ("chtc_ht", 1800.0, 17.326, 88.50, 34.65),
        ("udds", 1369.0, 11.990, 91.25, 31.53),
        ("hwfet", 765.0, 16.507, 96.40, 77.68),
        ("nedc", 1179.0, 11.022, 120.00, 33.66),
        ("manhattan", 1089.0, 3.324, 40.72, 10.99),
        ("ny_bus", 600.0, 0.989, 49.57, 5.94),
        ("china_city_bus", 1313.0, 5.898, 60.00, 16.17),
    ];

    #[test]
    fn every_builtin_parses_and_is_listed_once() {
        assert_eq!(BUILTINS.len(), BUILTIN_NAMES.len());
        for (i, name) in Cycle::builtin_names().iter().enumerate() {
            assert_eq!(BUILTINS[i].0, *name);
            let c = Cycle::builtin(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(c.name, *name);
            assert_eq!(c.source, CycleSource::BuiltIn);
            assert!(c.steps() > 500, "{name}");
            assert!(Cycle::builtin_description(name).is_some());
        }
    }

    #[test]
    fn builtin_stats_match_sources_md() {
        for &(name, dur, dist, max, mean) in SOURCES_TABLE {
            let s = Cycle::builtin(name).unwrap().stats();
            assert_eq!(s.duration_s, dur, "{name} duration");
            assert_eq!(s.steps as f64, dur, "{name} steps");
            assert!(
                (s.distance_km - dist).abs() <= 0.0005,
                "{name} distance {}",
                s.distance_km
            );
            assert!(
                (s.max_speed_kmh - max).abs() <= 0.005,
                "{name} max {}",
                s.max_speed_kmh
            );
            assert!(
                (s.mean_speed_kmh - mean).abs() <= 0.005,
                "{name} mean {}",
                s.mean_speed_kmh
            );
        }
    }

    #[test]
    fn cltc_p_idle_time_and_count_match_published() {
        // SOURCES.md: 398 s idle = 22.11 % of 1800 s, 12 idle segments, 1402 s moving.
        let s = Cycle::builtin("cltc_p").unwrap().stats();
        assert_eq!(s.stop_time_s, 398.0);
        assert_eq!(s.stop_count, 12);
        assert!((s.distance_km / ((1800.0 - 398.0) / 3600.0) - 37.18).abs() < 0.005);
    }

    #[test]
    fn mine_cycles_have_grade_payload_and_ten_km() {
        for (name, p1, p2) in [
            ("mine_uphill", 18000.0, 0.0),
            ("mine_downhill", 0.0, 18000.0),
        ] {
            let c = Cycle::builtin(name).unwrap();
            let s = c.stats();
            assert_eq!(c.steps(), 1313);
            assert!((s.distance_km - 10.0).abs() < 1e-9, "{}", s.distance_km);
            assert_eq!(s.max_speed_kmh, 30.0);
            // Row 656 is the last of leg 1 (656 < 656.667 s), row 657 the first of leg 2.
            assert_eq!((c.grade_pct[656], c.payload_kg[656]), (6.0, Some(p1)));
            assert_eq!((c.grade_pct[657], c.payload_kg[657]), (-6.0, Some(p2)));
            let k = c.step_kinematics(656);
            assert!((k.grade_rad - 0.06f64.atan()).abs() < 1e-15);
            assert_eq!(k.payload_kg, Some(p1));
        }
    }

    #[test]
    fn step_kinematics_follow_model_section_1() {
        let c = Cycle::from_csv_str(
            "t",
            "time_s,speed_kmh,grade_pct\n0,0,10\n1,36,-5\n2,18,0\n",
            CycleSource::Generated,
        )
        .unwrap();
        assert_eq!(c.steps(), 2);
        let k0 = c.step_kinematics(0);
        assert!((k0.v_mean_ms - 5.0).abs() < 1e-12);
        assert!((k0.accel_ms2 - 10.0).abs() < 1e-12);
        assert!((k0.grade_rad - 0.1f64.atan()).abs() < 1e-15);
        assert_eq!(k0.payload_kg, None);
        let k1 = c.step_kinematics(1);
        assert!((k1.v_mean_ms - 7.5).abs() < 1e-12);
        assert!((k1.accel_ms2 + 5.0).abs() < 1e-12);
        assert!((k1.grade_rad - (-0.05f64).atan()).abs() < 1e-15);
        assert!((c.stats().distance_km - 0.0125).abs() < 1e-15);
    }

    #[test]
    fn non_mine_builtins_round_trip_byte_for_byte() {
        for &(name, text, _) in BUILTINS {
            let c = Cycle::builtin(name).unwrap();
            let again =
                Cycle::from_csv_str("again", &c.to_csv_string(), CycleSource::BuiltIn).unwrap();
            assert_eq!(again.speed_kmh, c.speed_kmh);
            assert_eq!(again.grade_pct, c.grade_pct);
            assert_eq!(again.payload_kg, c.payload_kg);
            if !name.starts_with("mine_") {
                assert_eq!(c.to_csv_string(), text, "{name}");
            }
        }
    }

    #[test]
    fn header_columns_any_order_empty_payload_bom_crlf() {
        let c = Cycle::from_csv_str(
            "x.csv",
            "\u{feff}payload_kg,speed_kmh,time_s\r\n100,0,0\r\n,5,1\r\n",
            CycleSource::Generated,
        )
        .unwrap();
        assert_eq!(c.speed_kmh, vec![0.0, 5.0]);
        assert_eq!(c.payload_kg, vec![Some(100.0), None]);
        assert_eq!(c.grade_pct, vec![0.0, 0.0]);
    }

    #[test]
    fn errors_name_label_and_line() {
        let cases = [
            (
                "time_s,speed_kmh\n0,0\n1,NaN\n",
                "x.csv:3: speed_kmh is NaN",
            ),
            ("time_s,speed_kmh\n0,0\n2,1\n", "x.csv:3: time_s is 2 but 1"),
            ("time_s,speed_kmh\n0,0\n", "x.csv:3: only 1 data row"),
            (
                "time_s,speed_kmh,foo\n0,0,1\n1,0,1\n",
                "x.csv:1: bad header: unknown column 'foo'",
            ),
            ("", "x.csv:1: empty file"),
        ];
        for (text, want) in cases {
            let e = Cycle::from_csv_str("x.csv", text, CycleSource::Generated).unwrap_err();
            assert!(e.to_string().starts_with(want), "{e} / {want}");
        }
    }

    #[test]
    fn likely_causes_are_named() {
        let cases = [
            (
                "time_s;speed_kmh\n0;0\n1;3,6\n",
                "x.csv:1: bad header: looks like a ';'-separated file with decimal commas; hess needs ',' separators and '.' decimals",
            ),
            (
                "time_s;speed_kmh\n0;0\n1;3\n",
                "x.csv:1: bad header: looks like a ';'-separated file; hess needs",
            ),
            (
                "time_s\tspeed_kmh\n0\t0\n1\t3\n",
                "x.csv:1: bad header: looks like a tab-separated file; hess needs",
            ),
            (
                "time_s,speed_kmh,\n0,0,\n1,1,\n",
                "x.csv:1: bad header: the header ends with an empty column (a trailing ',')",
            ),
            (
                "time_s,,speed_kmh\n0,0,0\n1,1,1\n",
                "x.csv:1: bad header: column 2 has no name",
            ),
            (
                "time_s,speed_kmh\n0,0,\n1,1,\n",
                "x.csv:2: row has 3 fields, the header has 2; the extra fields are empty",
            ),
            (
                "Time_s,speed_kmh\n0,0\n1,1\n",
                "x.csv:1: bad header: unknown column 'Time_s' (did you mean 'time_s'? names are lower case)",
            ),
            (
                "time_s,speed\n0,0\n1,1\n",
                "x.csv:1: bad header: unknown column 'speed' (did you mean 'speed_kmh'? the unit is part of the name)",
            ),
            (
                "time_s,speed_kmh\n0,0\n1,\"3,6\"\n",
                "x.csv:3: speed_kmh: cannot read '3,6' as a number; a decimal comma? hess needs '.' decimals",
            ),
            (
                "time_s,speed_kmh\n0,0\n1,1e308\n",
                "x.csv:3: speed_kmh = 1e308 exceeds the sanity limit of 500 km/h",
            ),
            (
                "time_s,speed_kmh\n0,0\n1e308,1\n",
                "x.csv:3: time_s is 1e308 but 1 was expected",
            ),
        ];
        for (text, want) in cases {
            let e = Cycle::from_csv_str("x.csv", text, CycleSource::Generated).unwrap_err();
            assert!(e.to_string().starts_with(want), "{e}\n{want}");
        }
    }

    #[test]
    fn an_unbalanced_quote_quotes_80_characters_not_the_file() {
        let mut text = String::from("time_s,speed_kmh\n0,0\n1,\"5\n");
        for t in 2..2000 {
            text.push_str(&format!("{t},5\n"));
        }
        let e = Cycle::from_csv_str("q.csv", &text, CycleSource::Generated)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("q.csv:3: speed_kmh: cannot read '5\\n2,5\\n3,5"),
            "{e}"
        );
        assert!(e.contains("…' ("), "{e}");
        assert!(e.ends_with("lines: an unbalanced '\"'?"), "{e}");
        assert!(e.len() < 300, "{} bytes: {e}", e.len());
    }

    #[test]
    fn cut_and_short_number() {
        assert_eq!(cut("a\tb"), "a\\tb");
        assert_eq!(cut(&"é".repeat(100)).chars().count(), MAX_EXCERPT_CHARS + 1);
        assert_eq!(quoted("ab"), "'ab'");
        assert_eq!(short_number(6.0), "6");
        assert_eq!(short_number(0.0), "0");
        assert_eq!(short_number(1e308), "1e308");
        assert_eq!(short_number(-2.5e-300), "-2.5e-300");
        assert_eq!(short_number(0.001), "0.001");
    }

    #[test]
    fn row_limit_errors_at_the_first_row_past_it() {
        let text = "time_s,speed_kmh\n0,0\n1,1\n2,1\n3,0\n";
        assert!(Cycle::parse_csv("r.csv", text, CycleSource::Generated, 4).is_ok());
        let e = Cycle::parse_csv("r.csv", text, CycleSource::Generated, 3).unwrap_err();
        assert!(
            matches!(
                e,
                CycleError::TooManyRows {
                    line: 5,
                    max: 3,
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string().starts_with("r.csv:5: more than 3 data rows"),
            "{e}"
        );
    }

    #[test]
    fn unknown_names_list_the_builtins() {
        let e = Cycle::builtin("cltcp").unwrap_err().to_string();
        assert!(
            e.contains("cltcp") && e.contains("cltc_p") && e.contains("ny_bus"),
            "{e}"
        );
        let e = Cycle::load("cltcp").unwrap_err().to_string();
        assert!(
            e.contains("neither a built-in") && e.contains("mine_uphill"),
            "{e}"
        );
        let e = Cycle::load("no/such/file.csv").unwrap_err().to_string();
        assert!(e.starts_with("no/such/file.csv: cannot read"), "{e}");
    }

    #[test]
    fn load_reads_a_file_and_names_it_after_the_stem() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("my_cycle.csv");
        std::fs::write(&path, "time_s,speed_kmh\n0,0\n1,3.6\n2,0\n").unwrap();
        let c = Cycle::load(path.to_str().unwrap()).unwrap();
        assert_eq!(c.name, "my_cycle");
        assert_eq!(c.source, CycleSource::File(path.clone()));
        assert!((c.stats().distance_km - 0.001).abs() < 1e-15);
    }
}

#[cfg(test)]
mod proptests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]

        /// Any text at all gives Ok or a labelled error, never a panic.
        #[test]
        fn any_text_is_ok_or_a_labelled_error(text in "(time_s,speed_kmh(,grade_pct)?\n)?[0-9.,eE+ naif\n-]{0,200}") {
            match Cycle::from_csv_str("p.csv", &text, CycleSource::Generated) {
                Ok(c) => prop_assert!(c.steps() >= 1),
                Err(e) => {
                    let msg = e.to_string();
                    prop_assert!(msg.starts_with("p.csv:"), "{}", msg);
                }
            }
        }

        /// Every valid cycle survives a round trip through `to_csv_string` unchanged.
        #[test]
        fn valid_cycles_round_trip(
            rows in proptest::collection::vec(
                (0.0..=MAX_SPEED_KMH, -MAX_GRADE_PCT..=MAX_GRADE_PCT, proptest::option::of(0.0..=MAX_PAYLOAD_KG)),
                2..60,
            )
        ) {
            let c = Cycle {
                name: "p".into(),
                source: CycleSource::Generated,
                time_s: (0..rows.len()).map(|i| i as f64).collect(),
                speed_kmh: rows.iter().map(|r| r.0).collect(),
                grade_pct: rows.iter().map(|r| r.1).collect(),
                payload_kg: rows.iter().map(|r| r.2).collect(),
            };
            let again = Cycle::from_csv_str("p.csv", &c.to_csv_string(), CycleSource::Generated).unwrap();
            prop_assert_eq!(&again.speed_kmh, &c.speed_kmh);
            prop_assert_eq!(&again.grade_pct, &c.grade_pct);
            // A column with no payload at all is not written and reads back as all None.
            prop_assert_eq!(&again.payload_kg, &c.payload_kg);
            let s = c.stats();
            prop_assert!(s.distance_km >= 0.0 && s.mean_speed_kmh <= s.max_speed_kmh + 1e-9);
        }
    }
}
