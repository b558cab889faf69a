//! Bad-input catalogue, plant and DP side (issue 10): cycles that drive the battery past its SoC
//! window (10.2) and long cycles for the DP's memory (10.8).

use hess::config::{self, Preset};
use hess::cycle::Cycle;
use hess::dp::{self, DpSetup, KernelMode};
use hess::report::text::dp_text;
use hess::sim::scenario::Scenario;
use hess::sim::simulate::RunResult;
use hess::sim::strategy::BatteryOnly;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::fmt::Write as _;

/// The system allocator, counting per thread the bytes this thread holds and their peak (the
/// tests of this file run in parallel; the DP runs on the test's own thread).
struct PerThread;

thread_local! {
    static HELD: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn count(delta: isize) {
    // (at thread exit the counters may be gone: then nothing is counted)
    let _ = HELD.try_with(|h| {
        h.set(h.get() + delta);
        let _ = PEAK.try_with(|p| p.set(p.get().max(h.get())));
    });
}

// SAFETY: every call is forwarded to the system allocator unchanged; only counters are added
// (const thread-locals without destructors, which never allocate).
unsafe impl GlobalAlloc for PerThread {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = System.alloc(l);
        if !p.is_null() {
            count(l.size() as isize);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l);
        count(-(l.size() as isize));
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = System.realloc(p, l, new);
        if !q.is_null() {
            count(new as isize - l.size() as isize);
        }
        q
    }
}

#[global_allocator]
static ALLOC: PerThread = PerThread;

/// The peak of the bytes this thread holds during `f`, above what it held before.
fn peak_bytes<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = HELD.with(|h| h.get());
    PEAK.with(|p| p.set(base));
    let out = f();
    (out, (PEAK.with(|p| p.get()) - base) as usize)
}

/// A cycle CSV written to a temporary directory and loaded from there, as a user would.
fn cycle_file(name: &str, rows: impl Iterator<Item = (f64, f64)>) -> Cycle {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("time_s,speed_kmh,grade_pct\n");
    for (t, (v, g)) in rows.enumerate() {
        let _ = writeln!(text, "{t},{v},{g}");
    }
    let path = dir.path().join(format!("{name}.csv"));
    std::fs::write(&path, text).unwrap();
    Cycle::load(path.to_str().unwrap()).unwrap()
}

/// 20,000 s at 60 km/h up a 20 % grade (issue 10.2: SoC_bat reached −5.0 unflagged).
fn long_climb() -> Cycle {
    cycle_file("climb", (0..20_000).map(|_| (60.0, 20.0)))
}

/// CLTC-P down a −40 % grade (issue 10.2: SoC_bat reached 1.06, cells at 5.3 V, unflagged).
fn cltc_p_downhill() -> Cycle {
    let c = Cycle::builtin("cltc_p").unwrap();
    cycle_file(
        "cltc_p_down",
        c.speed_kmh.clone().into_iter().map(|v| (v, -40.0)),
    )
}

fn battery_only(preset: &Preset, cycle: &Cycle, sc: Option<&str>) -> RunResult {
    Scenario::new(preset, cycle, sc.map(|s| s.parse().unwrap()), None)
        .unwrap()
        .run(&mut BatteryOnly, 0.75, true)
}

/// MODEL.md §6 energy identity over the delivered demand: Σ(P_bat,int + u) = Σ(P_d − shortfall −
/// window part + losses), and every recorded SoC_bat inside the window.
fn check_run(r: &RunResult, lo: f64, hi: f64, what: &str) {
    let (mut lhs, mut rhs, mut scale) = (0.0, 0.0, 0.0);
    for o in &r.outcomes {
        lhs += o.p_bat_int_w + o.u_w;
        rhs += o.delivered_w() + o.loss_bat_w + o.loss_sc_w + o.loss_dcdc_w;
        scale += (o.p_bat_int_w + o.u_w).abs();
        assert!(
            (lo..=hi).contains(&o.soc_bat_next),
            "{what}: SoC_bat {} outside [{lo}, {hi}]",
            o.soc_bat_next
        );
    }
    assert!((lhs - rhs).abs() <= 1e-9 * scale, "{what}: energy identity");
    let s = &r.summary;
    assert!(s.min_soc_bat >= lo && s.max_soc_bat <= hi, "{what}");
    assert!((lo..=hi).contains(&s.soc_bat_final), "{what}");
}

#[test]
fn a_long_climb_empties_the_battery_flagged() {
    let p = Preset::load("sedan").unwrap();
    let r = battery_only(&p, &long_climb(), None);
    check_run(&r, 0.0, 1.0, "climb");
    let s = &r.summary;
    assert!(s.battery_empty_steps > 10_000, "{}", s.battery_empty_steps);
    assert!(s.battery_empty_kwh > 50.0, "{}", s.battery_empty_kwh);
    assert_eq!((s.battery_full_steps, s.battery_full_kwh), (0, 0.0));
    assert_eq!(s.min_soc_bat, 0.0);
    assert!(s.flagged);
}

#[test]
fn a_steep_descent_fills_the_battery_flagged() {
    let p = Preset::load("sedan").unwrap();
    for sc in [None, Some("109s1p")] {
        let r = battery_only(&p, &cltc_p_downhill(), sc);
        check_run(&r, 0.0, 1.0, "descent");
        let s = &r.summary;
        assert!(s.battery_full_steps > 100, "{}", s.battery_full_steps);
        assert!(s.battery_full_kwh > 1.0, "{}", s.battery_full_kwh);
        assert_eq!(s.battery_empty_steps, 0);
        assert_eq!(s.max_soc_bat, 1.0);
        assert!(s.flagged);
    }
}

/// The window is a preset key: a narrower one is the one enforced, and the initial SoC must lie
/// in it.
#[test]
fn the_window_comes_from_the_preset() {
    let sedan = config::builtin_text("sedan").unwrap();
    let text = format!("{sedan}\n[battery_cell]\nsoc_min = 0.7\nsoc_max = 0.85\n");
    let p = Preset::from_toml_str("narrow.toml", &text).unwrap();
    let r = battery_only(&p, &Cycle::builtin("cltc_p").unwrap(), None);
    // CLTC-P from 0.8 takes about 0.04 of SoC: it reaches 0.7 only if repeated
    let four = Cycle::builtin("cltc_p").unwrap().speed_kmh.repeat(4);
    let r4 = battery_only(
        &p,
        &cycle_file("cltc_p_x4", four.into_iter().map(|v| (v, 0.0))),
        None,
    );
    check_run(&r4, 0.7, 0.85, "narrow");
    assert!(r4.summary.battery_empty_steps > 0 && r4.summary.flagged);
    assert_eq!(r4.summary.min_soc_bat, 0.7);
    assert_eq!(r.summary.battery_empty_steps, 0);
    for (extra, key) in [
        ("soc_min = 0.85\nsoc0 = 0.8\n", "battery_cell.soc0"),
        (
            "soc_min = 0.5\nsoc_max = 0.5\nsoc0 = 0.5\n",
            "battery_cell.soc_max",
        ),
        ("soc_max = 1.2\n", "battery_cell.soc_max"),
        ("soc_min = -0.1\n", "battery_cell.soc_min"),
    ] {
        let text = format!("{sedan}\n[battery_cell]\n{extra}");
        let e = Preset::from_toml_str("bad.toml", &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains(key), "{extra}: {e}");
    }
}

/// A cell outside [v_min, v_max] flags the run (it was counted but not flagged): the Bus's
/// battery-only run on its paper cycle has such steps.
#[test]
fn cell_voltage_outside_its_window_flags_the_run() {
    let p = Preset::load("bus").unwrap();
    let s = battery_only(&p, &Cycle::builtin("china_city_bus").unwrap(), None).summary;
    assert!(s.cell_voltage_violation_steps > 0);
    assert_eq!(s.over_limit_steps + s.trace_miss_steps, 0);
    assert_eq!(s.battery_empty_steps + s.battery_full_steps, 0);
    assert!(s.flagged);
}

/// The DP treats leaving the window as infeasible: `hess dp` reports the trajectory infeasible
/// and flagged and says so; the sweep's trajectories are infeasible; a cycle whose reference run
/// empties the battery names that in the error.
#[test]
fn dp_reports_the_window_as_infeasible() {
    let p = Preset::load("sedan").unwrap();
    let sc = "109s1p".parse().unwrap();
    let down = cltc_p_downhill();
    let (r, _) = dp::run_dp(&p, &down, sc, 0.75, None, false).unwrap();
    assert!(!r.dp_feasible && r.summary.flagged);
    assert!(r.reference_window_steps > 0);
    assert!(r.summary.battery_full_steps > 0);
    let text = dp_text(&r);
    assert!(
        text.contains("INFEASIBLE: SoC_bat leaves its window"),
        "{text}"
    );
    let setup = DpSetup::new(&p, &down, sc, None).unwrap();
    let (_, trajs) = dp::solve(&setup, &p.dp.soc0, KernelMode::Pruned, false).unwrap();
    assert!(trajs.iter().all(|t| !t.feasible));
    let e = dp::run_dp(&p, &long_climb(), sc, 0.75, None, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("SoC_bat leaves its window [0, 1]"), "{e}");
    // and a paper scenario stays feasible and unflagged
    let (r, _) = dp::run_dp(
        &p,
        &Cycle::builtin("cltc_p").unwrap(),
        sc,
        0.75,
        None,
        false,
    )
    .unwrap();
    assert!(r.dp_feasible && !r.summary.flagged && r.reference_window_steps == 0);
}

/// Issue 10.8: the DP took ~10 KB per step (1 GB for 100,000 steps). On a horizon past its
/// full-tables budget it keeps only every √steps-th cost-to-go row: a few hundred bytes per step
/// for the setup and the whole solve, as its estimate says, with the same results.
#[test]
fn dp_memory_per_step_on_a_long_cycle() {
    let p = Preset::load("sedan").unwrap();
    let c = Cycle::builtin("cltc_p").unwrap();
    let long = cycle_file(
        "cltc_p_x11",
        c.speed_kmh.repeat(11).into_iter().map(|v| (v, 0.0)),
    );
    let sc = "109s1p".parse().unwrap();
    let (setup, setup_bytes) = peak_bytes(|| DpSetup::new(&p, &long, sc, None).unwrap());
    let steps = setup.p_d_w.len();
    assert!(steps > 19_000);
    let ((_, trajs), solve_bytes) =
        peak_bytes(|| dp::solve(&setup, &p.dp.soc0, KernelMode::Pruned, false).unwrap());
    let per_step = (setup_bytes + solve_bytes) / steps;
    assert!(per_step <= 400, "{per_step} B per step");
    assert!(
        trajs.iter().all(|t| t.feasible),
        "SoC_bat stays inside on 11 CLTC-P"
    );
    let problem = setup.problem(KernelMode::Pruned).unwrap();
    let est = dp::memory_estimate_bytes(&problem, p.dp.soc0.len(), false);
    assert!(
        est / 2 <= solve_bytes && solve_bytes <= 2 * est,
        "estimate {est} B, measured {solve_bytes} B"
    );
    // the paper cycle itself keeps everything (the fast path), and the estimate says so
    let short = DpSetup::new(&p, &c, sc, None).unwrap();
    let problem = short.problem(KernelMode::Pruned).unwrap();
    assert_eq!(hess::dp::engine::Problem::keep_every(&problem), 1);
    let (_, measured) =
        peak_bytes(|| dp::solve(&short, &p.dp.soc0, KernelMode::Pruned, false).unwrap());
    let est = dp::memory_estimate_bytes(&problem, p.dp.soc0.len(), false);
    assert!(
        est / 2 <= measured && measured <= 2 * est,
        "{est} vs {measured}"
    );
}
