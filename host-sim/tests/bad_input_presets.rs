//! The bad-input catalogue for preset files (issue 10 item 5, issue 9 item 5): one regression test
//! per defect. Every bad file is refused with an error naming the file and the key path; through
//! the binary, with a non-zero exit and no panic.

use hess::config::{Preset, PresetError, Problem};
use std::path::PathBuf;
use std::process::Command;

/// The Sedan's OCV table (common.toml), as text with one value replaced.
const OCV_V: [&str; 14] = [
    "2.50", "3.065", "3.197", "3.212", "3.234", "3.270", "3.292", "3.300", "3.304", "3.311",
    "3.335", "3.343", "3.345", "3.53",
];

struct Dir(tempfile::TempDir);

impl Dir {
    fn new() -> Dir {
        Dir(tempfile::tempdir().unwrap())
    }
    fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

/// Load `text` as file `name`; it must fail, naming the file and every key of `keys`.
fn refused(name: &str, text: &str, keys: &[&str]) -> String {
    let d = Dir::new();
    let f = d.file(name, text);
    let path = f.to_str().unwrap();
    let e = match Preset::load(path) {
        Ok(_) => panic!("{name} was accepted:\n{text}"),
        Err(e) => e.to_string(),
    };
    assert!(e.starts_with(path), "the error names the file: {e}");
    for k in keys {
        assert!(e.contains(&format!("`{k}`")), "`{k}` missing from: {e}");
    }
    e
}

/// A Sedan whose OCV voltage `i` is `v`.
fn sedan_with_ocv_v(i: usize, v: &str) -> String {
    let mut ocv = OCV_V;
    ocv[i] = v;
    format!(
        "base = \"sedan\"\n[battery_cell]\nocv_v = [{}]\n",
        ocv.join(", ")
    )
}

fn hess(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hess"))
        .args(args)
        .output()
        .expect("run hess")
}

#[test]
fn ocv_typo_3343_for_3_343_is_refused() {
    let e = refused(
        "typo.toml",
        &sedan_with_ocv_v(11, "3343"),
        &["battery_cell.ocv_v[11]"],
    );
    assert!(e.contains("3343 is outside [2.5, 3.6]"), "{e}");
}

#[test]
fn ocv_zero_negative_and_huge_are_refused() {
    for v in ["0.0", "-3.3", "1e308", "nan", "inf"] {
        let e = refused(
            "ocv.toml",
            &sedan_with_ocv_v(5, v),
            &["battery_cell.ocv_v[5]"],
        );
        assert!(e.len() < 400, "short message for {v}: {e}");
    }
}

#[test]
fn reversed_ocv_curve_is_refused() {
    let mut ocv = OCV_V;
    ocv.reverse();
    let text = format!(
        "base = \"sedan\"\n[battery_cell]\nocv_v = [{}]\n",
        ocv.join(", ")
    );
    let e = refused("reversed.toml", &text, &["battery_cell.ocv_v[1]"]);
    assert!(e.contains("rises with the state of charge"), "{e}");
}

#[test]
fn ocv_table_shape_is_checked() {
    // too few voltages for the SoC points
    refused(
        "short.toml",
        "base = \"sedan\"\n[battery_cell]\nocv_v = [2.5, 3.5]\n",
        &["battery_cell.ocv_v"],
    );
    // a table that stops short of full charge would be held flat above 0.8
    refused(
        "partial.toml",
        "base = \"sedan\"\n[battery_cell]\nocv_soc = [0.0, 0.5, 0.8]\nocv_v = [2.5, 3.3, 3.335]\n",
        &["battery_cell.ocv_soc[2]"],
    );
    // SoC points that do not rise
    refused(
        "flat.toml",
        "base = \"sedan\"\n[battery_cell]\nocv_soc = [0.0, 0.5, 0.5, 1.0]\nocv_v = [2.5, 3.3, 3.3, 3.5]\n",
        &["battery_cell.ocv_soc[2]"],
    );
}

#[test]
fn battery_soc0_at_the_window_edge_is_refused() {
    for x in ["0.0", "1.0", "-0.1"] {
        refused(
            "soc0.toml",
            &format!("base = \"sedan\"\n[battery_cell]\nsoc0 = {x}\n"),
            &["battery_cell.soc0"],
        );
    }
}

#[test]
fn empty_dp_soc0_is_refused() {
    let e = refused(
        "soc0.toml",
        "base = \"sedan\"\n[dp]\nsoc0 = []\n",
        &["dp.soc0"],
    );
    assert!(e.contains("at least one"), "{e}");
    // and outside the SC window [0.5, 1]
    refused(
        "soc0.toml",
        "base = \"sedan\"\n[dp]\nsoc0 = [0.5, 0.3]\n",
        &["dp.soc0[1]"],
    );
}

#[test]
fn duplicate_era_names_are_refused() {
    let text = "base = \"sedan\"\n[prices]\nera = [\
        { name = \"2026\", battery_cny_kwh = 756.0, sc_cny_kwh = 28000.0, battery_capacity_factor = 1.0 },\
        { name = \"2026\", battery_cny_kwh = 560.0, sc_cny_kwh = 1400.0, battery_capacity_factor = 1.0 }]\n";
    refused("eras.toml", text, &["prices.era[1].name"]);
    refused(
        "no-eras.toml",
        "base = \"sedan\"\n[prices]\nera = []\n",
        &["prices.era", "prices.default_era"],
    );
}

#[test]
fn zero_stored_energy_and_zero_bound_epsilon_are_refused() {
    refused(
        "energy.toml",
        "base = \"sedan\"\n[sc_cell]\nstored_energy_wh = 0.0\n",
        &["sc_cell.stored_energy_wh"],
    );
    refused(
        "eps.toml",
        "base = \"sedan\"\n[sizing]\nbound_epsilon = 0.0\n",
        &["sizing.bound_epsilon"],
    );
}

#[test]
fn every_problem_is_listed_in_one_error() {
    let text = format!(
        "{}[sizing]\nbound_epsilon = 0.0\n[dp]\nsoc0 = []\n[vehicle]\ncd = -1.0\n",
        sedan_with_ocv_v(11, "3343")
    );
    let e = refused(
        "many.toml",
        &text,
        &[
            "battery_cell.ocv_v[11]",
            "sizing.bound_epsilon",
            "dp.soc0",
            "vehicle.cd",
        ],
    );
    assert!(e.contains("4 problems"), "{e}");
}

/// A file with only the keys that differ, without `base`, names every missing key at once.
#[test]
fn all_missing_keys_in_one_error() {
    let d = Dir::new();
    let f = d.file("partial.toml", "[vehicle]\nm_veh_kg = 1890\n");
    let e = Preset::load(f.to_str().unwrap()).unwrap_err();
    let PresetError::Keys { problems, .. } = &e else {
        panic!("{e}")
    };
    let missing: Vec<&str> = problems
        .iter()
        .filter(|p| p.problem == Problem::Missing)
        .map(|p| p.key.as_str())
        .collect();
    let want = [
        "name",
        "description",
        "default_cycle",
        "dcdc.rating_w",
        "dcdc.module_kg",
        "dcdc.module_m3",
        "vehicle.m_load_kg",
        "vehicle.cr",
        "vehicle.cd",
        "vehicle.rho_kg_m3",
        "vehicle.af_m2",
        "vehicle.r_w_m",
        "vehicle.i0",
        "vehicle.amt_ratios",
        "vehicle.cargo_m3",
        "vehicle.annual_km",
        "motor.t_max_nm",
        "motor.n_max_rpm",
        "battery.ns",
        "battery.np",
        "battery.cell_ah",
        "battery.cell_kg",
        "battery.cell_m3",
        "battery.k_m",
    ];
    assert_eq!(missing, want);
    assert_eq!(problems.len(), want.len(), "nothing but the missing keys");
    let text = e.to_string();
    assert!(
        text.contains("24 missing keys") && text.contains("base = \"sedan\""),
        "{text}"
    );
}

/// Unknown keys are listed together too, each with its table's keys; a removed key says why; the
/// other keys are still checked.
#[test]
fn unknown_and_removed_keys() {
    let e = refused(
        "unknown.toml",
        "base = \"sedan\"\nspeed = 1\n[motor]\ntorque_boost = 2.0\n[vehicle]\nv_max_kmh = 180.0\n",
        &["speed", "motor.torque_boost", "vehicle.v_max_kmh"],
    );
    assert!(e.contains("3 problems"), "{e}");
    assert!(e.contains("this table has: t_max_nm, n_max_rpm)"), "{e}");
    assert!(
        e.contains("motor, battery, base)"),
        "the top level lists `base`: {e}"
    );
    assert!(e.contains("n_max"), "the removal is explained: {e}");
}

/// "A Sedan with 5 % more mass" is three lines; everything else is the Sedan's.
#[test]
fn base_sedan_with_more_mass() {
    let d = Dir::new();
    let f = d.file(
        "heavy_sedan.toml",
        "base = \"sedan\"\n[vehicle]\nm_veh_kg = 1890\n",
    );
    let p = Preset::load(f.to_str().unwrap()).unwrap();
    let mut want = Preset::load("sedan").unwrap();
    assert_eq!(p.vehicle.m_veh_kg, 1890.0);
    assert_eq!(p.name, "heavy_sedan");
    assert!(
        p.description.contains("built-in `sedan`"),
        "{}",
        p.description
    );
    want.vehicle.m_veh_kg = 1890.0;
    want.name = p.name.clone();
    want.description = p.description.clone();
    assert_eq!(p.to_toml_string(), want.to_toml_string());
    // the shown preset is a complete file that loads to the same values
    let shown = d.file("shown.toml", &p.to_toml_string());
    assert_eq!(
        Preset::load(shown.to_str().unwrap())
            .unwrap()
            .to_toml_string(),
        p.to_toml_string()
    );
    // and the binary runs it: heavier, so more traction energy than the Sedan
    let json = |v: &str| -> serde_json::Value {
        let o = hess(&["simulate", "--vehicle", v, "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (a, b) = (json("sedan"), json(f.to_str().unwrap()));
    assert!(
        b["energy_demand_kwh"].as_f64() > a["energy_demand_kwh"].as_f64(),
        "{a} vs {b}"
    );
}

#[test]
fn unknown_keys_do_not_hide_range_problems() {
    refused(
        "both.toml",
        "base = \"sedan\"\n[motor]\ntorque_boost = 2.0\n[sizing]\nbound_epsilon = 0.0\n",
        &["motor.torque_boost", "sizing.bound_epsilon"],
    );
}

#[test]
fn unknown_base_names_the_file_and_the_choices() {
    let e = refused("lorry.toml", "base = \"lorry\"\n", &["base"]);
    assert!(
        e.contains("`lorry`") && e.contains("sedan, suv, bus, truck"),
        "{e}"
    );
}

/// Through the binary: exit code non-zero, the file and key path on stderr, no panic.
#[test]
fn the_binary_refuses_with_file_and_key() {
    let d = Dir::new();
    let cases = [
        (
            "typo.toml",
            sedan_with_ocv_v(11, "3343"),
            "battery_cell.ocv_v[11]",
        ),
        (
            "soc0.toml",
            "base = \"sedan\"\n[battery_cell]\nsoc0 = 0\n".into(),
            "battery_cell.soc0",
        ),
        (
            "dp.toml",
            "base = \"sedan\"\n[dp]\nsoc0 = []\n".into(),
            "dp.soc0",
        ),
        (
            "eps.toml",
            "base = \"sedan\"\n[sizing]\nbound_epsilon = 0\n".into(),
            "sizing.bound_epsilon",
        ),
        ("base.toml", "base = \"lorry\"\n".into(), "base"),
    ];
    for (name, text, key) in cases {
        let f = d.file(name, &text);
        let path = f.to_str().unwrap();
        for cmd in [
            &["simulate", "--vehicle", path][..],
            &["presets", "show", path],
        ] {
            let o = hess(cmd);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{name}: {cmd:?} succeeded");
            assert!(!err.contains("panicked"), "{name}: {err}");
            assert!(
                err.contains(path) && err.contains(&format!("`{key}`")),
                "{name}: {err}"
            );
            assert!(o.stdout.is_empty(), "{name}: no output on error");
        }
    }
}

/// Issue 22 item 9: `[battery] cell_ah = 0.1` lies in its range (0, 2000] but runs the cells at
/// a C-rate of thousands, where the §7 aging law overflowed: the capacity loss and the cost were
/// `inf` (flagged). Refused before running, naming the key, the C-rate and the smallest cell
/// that passes; that cell runs with finite figures.
#[test]
fn a_cell_so_small_that_aging_overflows_is_refused_naming_the_least_size() {
    let d = Dir::new();
    let f = d.file(
        "tiny.toml",
        "base = \"sedan\"\nname = \"tiny\"\n[battery]\ncell_ah = 0.1\n",
    );
    let path = f.to_str().unwrap();
    let o = hess(&["simulate", "--vehicle", path, "--json"]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(o.stdout.is_empty() && !err.contains("panicked"), "{err}");
    for needle in [
        path,
        "`battery.cell_ah`",
        "0.1 Ah makes the model non-finite",
        "the C-rate is",
        "an infinite capacity loss (exp overflows)",
        "more than the whole life (aging.eol_loss = 0.2)",
    ] {
        assert!(err.contains(needle), "`{needle}` missing from: {err}");
    }
    // the smallest size the message names passes, and its run has finite figures
    let least: f64 = err
        .split("must be at least ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no least size in: {err}"));
    assert!(least > 0.1 && least < 150.0, "{least}");
    let ok = d.file(
        "least.toml",
        &format!("base = \"sedan\"\nname = \"least\"\n[battery]\ncell_ah = {least}\n"),
    );
    let o = hess(&["simulate", "--vehicle", ok.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in ["capacity_loss_pct", "cost_per_100km"] {
        let x = v[k].as_f64();
        assert!(x.is_some_and(f64::is_finite), "{k} = {:?}", v[k]);
    }
    // a value just below it is refused
    let below = d.file(
        "below.toml",
        &format!(
            "base = \"sedan\"\nname = \"below\"\n[battery]\ncell_ah = {}\n",
            least * 0.99
        ),
    );
    let o = hess(&["presets", "show", below.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
}
