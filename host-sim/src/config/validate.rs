//! Checks across keys and tables, which a per-key range cannot express: the OCV table's shape,
//! the gear order, the era list, the DP's SoC lists against the SC window, the direction of the
//! feasibility scores, the (min, max) pairs. Each key path comes from the field itself ([`field!`]).

use super::check::{Entry, KeyProblem, Num, Validator};
use super::schema::Preset;
use std::cmp::Ordering;

/// Longest name accepted where a name becomes part of a file name.
const NAME_MAX: usize = 64;

/// A non-empty name of letters, digits and `extra`: safe inside one file-name component.
fn file_name_ok(s: &str, extra: &str) -> bool {
    !s.is_empty()
        && s.len() <= NAME_MAX
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || extra.contains(c))
}

impl Preset {
    /// Every problem of this preset: the per-key ranges of the schema, then the checks across
    /// keys; at most one per key (the first).
    pub(super) fn problems(&self) -> Vec<KeyProblem> {
        let mut v = Validator::default();
        Entry::check(self, "", &mut v);
        names(self, &mut v);
        ocv_table(self, &mut v);
        gears(self, &mut v);
        eras(self, &mut v);
        dp_lists(self, &mut v);
        feasibility_directions(self, &mut v);
        ordered_pairs(self, &mut v);
        aging_at_the_pack_limit(self, &mut v);
        let mut seen = std::collections::HashSet::new();
        v.problems.retain(|p| seen.insert(p.key.clone()));
        v.problems
    }
}

fn names(p: &Preset, v: &mut Validator) {
    let (name, key) = field!(p.name);
    if !file_name_ok(name, "_-.") {
        v.fail(
            key,
            format!("`{name}` must be 1–{NAME_MAX} letters, digits or `_ - .`: it names output directories (`hess size`)"),
        );
    }
    let (cycle, key) = field!(p.default_cycle);
    if cycle.trim().is_empty() {
        v.fail(key, "must name a built-in cycle or a CSV file");
    }
}

/// MODEL.md §4: OCV(SoC) by linear interpolation, held flat beyond the table's ends.
fn ocv_table(p: &Preset, v: &mut Validator) {
    let (xs, kx) = field!(p.battery_cell.ocv_soc);
    let (ys, ky) = field!(p.battery_cell.ocv_v);
    if xs.len() < 2 {
        v.fail(
            kx,
            format!(
                "has {} point(s); the interpolation needs at least 2",
                xs.len()
            ),
        );
        return;
    }
    if ys.len() != xs.len() {
        v.fail(
            ky,
            format!(
                "has {} values for the {} points of `{kx}`; the two lists pair up",
                ys.len(),
                xs.len()
            ),
        );
    }
    // an out-of-range point (reported already) would also break the order: one message is enough
    let (xs_ok, ys_ok) = (!v.has_problem(kx), !v.has_problem(ky));
    if let Some(i) =
        (1..xs.len()).find(|&i| xs_ok && xs[i].partial_cmp(&xs[i - 1]) != Some(Ordering::Greater))
    {
        v.fail(
            format!("{kx}[{i}]"),
            format!(
                "{} does not rise above the point before it, {}: the SoC points must rise strictly",
                Num(xs[i]),
                Num(xs[i - 1])
            ),
        );
    }
    for (i, end) in [(0, 0.0), (xs.len() - 1, 1.0)] {
        if xs[i] != end {
            v.fail(
                format!("{kx}[{i}]"),
                format!(
                    "is {}, must be {end}: the table must span the SoC window [0, 1] (MODEL.md §4), it is held flat beyond its ends",
                    Num(xs[i])
                ),
            );
        }
    }
    if let Some(i) = (1..ys.len()).find(|&i| ys_ok && ys[i] < ys[i - 1]) {
        v.fail(
            format!("{ky}[{i}]"),
            format!(
                "{} falls below the value before it, {}: the open-circuit voltage rises with the state of charge (a reversed or mistyped table)",
                Num(ys[i]),
                Num(ys[i - 1])
            ),
        );
    }
}

/// MODEL.md §2: gear 1 first; ties go to the lower gear index.
fn gears(p: &Preset, v: &mut Validator) {
    let (r, key) = field!(p.vehicle.amt_ratios);
    if let Some(i) = (1..r.len()).find(|&i| r[i].partial_cmp(&r[i - 1]) != Some(Ordering::Less)) {
        v.fail(
            format!("{key}[{i}]"),
            format!(
                "gear {}'s ratio {} is not below gear {i}'s {}: gears are listed from gear 1 (the largest ratio) and a repeated ratio is a duplicate gear",
                i + 1,
                Num(r[i]),
                Num(r[i - 1])
            ),
        );
    }
}

/// MODEL.md §8: the eras `--era` chooses from.
fn eras(p: &Preset, v: &mut Validator) {
    let (eras, key) = field!(p.prices.era);
    if eras.is_empty() {
        v.fail(key, "must list at least one era (MODEL.md §8)");
    }
    for (i, e) in eras.iter().enumerate() {
        let name_key = format!("{key}[{i}].{}", field!(e.name).1);
        if !file_name_ok(&e.name, "_-.+") {
            v.fail(
                &name_key,
                format!("`{}` must be 1–{NAME_MAX} letters, digits or `_ - . +`: it names output directories", e.name),
            );
        }
        if let Some(j) = eras[..i].iter().position(|o| o.name == e.name) {
            v.fail(
                &name_key,
                format!(
                    "`{}` repeats {key}[{j}]'s name: `--era {}` could pick only one of them",
                    e.name, e.name
                ),
            );
        }
    }
    let (default, dkey) = field!(p.prices.default_era);
    if !eras.iter().any(|e| e.name == *default) {
        let names: Vec<_> = eras.iter().map(|e| e.name.as_str()).collect();
        v.fail(
            dkey,
            format!(
                "era `{default}` is not in {key} (eras: {})",
                names.join(", ")
            ),
        );
    }
    let (ssb, skey) = field!(p.feasibility.sensitivity_ssb_era);
    if !eras.iter().any(|e| e.name == *ssb) {
        let names: Vec<_> = eras.iter().map(|e| e.name.as_str()).collect();
        v.fail(
            skey,
            format!("era `{ssb}` is not in {key} (eras: {})", names.join(", ")),
        );
    }
}

/// MODEL.md §9–§10: the DP's SoC values live in the SC window; u = 0 is a grid control.
fn dp_lists(p: &Preset, v: &mut Validator) {
    let ((lo, klo), (hi, khi)) = (field!(p.sc_cell.soc_min), field!(p.sc_cell.soc_max));
    let (lo, hi) = (*lo, *hi);
    let window = format!(
        "the SC window [{}, {}] (`{klo}`, `{khi}`)",
        Num(lo),
        Num(hi)
    );
    let inside = |x: f64| lo <= x && x <= hi;
    let (soc_final, key) = field!(p.dp.soc_final);
    if !inside(*soc_final) {
        v.fail(key, format!("{} is outside {window}", Num(*soc_final)));
    }
    let (tol, key) = field!(p.dp.soc_final_tol);
    if *tol > hi - lo {
        v.fail(
            key,
            format!(
                "{} is wider than {window}: the terminal rule would not constrain",
                Num(*tol)
            ),
        );
    }
    let (soc0, key) = field!(p.dp.soc0);
    if soc0.is_empty() {
        v.fail(
            key,
            "must list at least one initial SoC_sc: the sizing runs and averages over them (MODEL.md §9)",
        );
    }
    for (i, &x) in soc0.iter().enumerate() {
        if !inside(x) {
            v.fail(
                format!("{key}[{i}]"),
                format!("{} is outside {window}", Num(x)),
            );
        } else if let Some(j) = soc0[..i].iter().position(|&y| y == x) {
            v.fail(
                format!("{key}[{i}]"),
                format!(
                    "{} repeats {key}[{j}]: it would count twice in the sizing averages",
                    Num(x)
                ),
            );
        }
    }
    let (m, key) = field!(p.dp.control_points);
    if m % 2 == 0 {
        v.fail(
            key,
            format!(
                "{m} is even: an odd count puts u = 0 (SC idle) on the control grid (MODEL.md §10), e.g. {}",
                m + 1
            ),
        );
    }
}

/// MODEL.md §12: a better HESS scores more.
fn feasibility_directions(p: &Preset, v: &mut Validator) {
    for ((pair, key), rising) in [
        (field!(p.feasibility.degradation_reduction_pct), true),
        (field!(p.feasibility.cost_reduction_pct), true),
        (field!(p.feasibility.sc_cost_ratio_pct), false),
        (field!(p.feasibility.mass_ratio_pct), false),
        (field!(p.feasibility.volume_ratio_pct), false),
    ] {
        let ok = if rising {
            pair[1] > pair[0]
        } else {
            pair[1] < pair[0]
        };
        if !ok {
            v.fail(
                key,
                format!(
                    "[{}, {}] (0 points, 100 points) must {}: a {} scores more (MODEL.md §12)",
                    Num(pair[0]),
                    Num(pair[1]),
                    if rising { "rise" } else { "fall" },
                    if rising {
                        "larger reduction"
                    } else {
                        "smaller ratio"
                    }
                ),
            );
        }
    }
}

/// The largest exponent of the §7 Arrhenius factor taken: `exp` overflows past ~709.8, and a
/// factor of e^700 (10^304) has long left any fitted range.
const MAX_ARRHENIUS_EXPONENT: f64 = 700.0;

/// MODEL.md §4, §7: the current of the pack at its power limit (V_oc,max/(2R), per cell
/// V_oc,max/(2·r_cell)) must not age the battery past its end of life in one step. Each key
/// may lie in its range while together they do not: a 0.1 Ah cell runs at a C-rate of
/// thousands, where exp(k·C/(z·R·T)) overflows and the capacity loss and cost were `inf`
/// (or 10^58). Checked with the smallest `battery_capacity_factor` of the eras (the smallest
/// capacity, the highest C-rate); the message gives the smallest `battery.cell_ah` that passes.
fn aging_at_the_pack_limit(p: &Preset, v: &mut Validator) {
    let (cell_ah, key) = field!(p.battery.cell_ah);
    let (c, a) = (&p.battery_cell, &p.aging);
    let inputs = [
        key,
        field!(p.battery_cell.r_cell_ohm).1,
        field!(p.battery_cell.ocv_v).1,
        field!(p.constants.ts_s).1,
        field!(p.constants.gas_constant).1,
        field!(p.prices.era).1,
        "aging",
    ];
    if inputs.iter().any(|k| v.has_problem(k))
        || v.problems.iter().any(|q| q.key.starts_with("aging."))
    {
        return; // reported already; the figures below would mean nothing
    }
    let voc = c.ocv_v.iter().copied().fold(f64::NAN, f64::max);
    let i_cell = voc / (2.0 * c.r_cell_ohm);
    let factor = p
        .prices
        .era
        .iter()
        .map(|e| e.battery_capacity_factor)
        .fold(f64::INFINITY, f64::min);
    let factor = if factor.is_finite() { factor } else { 1.0 };
    let inv_zrt = 1.0 / (a.z * p.constants.gas_constant * a.temp_k);
    let exponent =
        |q_cell: f64| (-a.activation_j_mol + a.c_rate_j_mol * i_cell / (q_cell * factor)) * inv_zrt;
    // the capacity loss of one step at that current, as plant::aging computes it
    let step_loss = |q_cell: f64| {
        let x = exponent(q_cell);
        if x > MAX_ARRHENIUS_EXPONENT {
            return f64::INFINITY;
        }
        let ah = i_cell * p.constants.ts_s / 3600.0;
        match a.mode {
            super::AgingMode::Frozen => {
                a.coeff * a.q_ref.powf(a.q_ref_exponent) * a.rate_multiplier * ah * x.exp()
            }
            super::AgingMode::Exact => {
                let d0 = a.q_loss0.max(0.0).powf(1.0 / a.z);
                (d0 + a.d_coeff * x.exp() * ah * a.rate_multiplier).powf(a.z) - a.q_loss0
            }
        }
    };
    let loss = step_loss(*cell_ah);
    if loss.is_finite() && loss <= a.eol_loss {
        return;
    }
    // the loss falls as the cell grows: the smallest cell that passes, by bisection
    let top = 2000.0; // the range's upper end
    let least = (step_loss(top) <= a.eol_loss).then(|| {
        let (mut lo, mut hi) = (*cell_ah, top);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if step_loss(mid) <= a.eol_loss {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    });
    let c_rate = i_cell / (cell_ah * factor);
    let shown = if loss.is_finite() {
        format!("{} of capacity", Num(loss))
    } else {
        "an infinite capacity loss (exp overflows)".to_string()
    };
    v.fail(
        key,
        format!(
            "{} Ah makes the model non-finite: at the pack limit (OCV {} V, r_cell_ohm {} Ω: {:.0} A per cell) the C-rate is {:.0}, and one {} s step of MODEL.md §7 aging there is {shown}, more than the whole life (aging.eol_loss = {}); {}",
            Num(*cell_ah),
            Num(voc),
            Num(c.r_cell_ohm),
            i_cell,
            c_rate,
            Num(p.constants.ts_s),
            Num(a.eol_loss),
            match least {
                Some(q) => format!("with these cells and aging keys `{key}` must be at least {} Ah", Num((q * 1e3).ceil() / 1e3)),
                None => "no cell size up to 2000 Ah is enough: check battery_cell.r_cell_ohm and the aging keys (c_rate_j_mol, temp_k)".to_string(),
            }
        ),
    );
}

/// (min, max) pairs: min first; a map's price range must also have a width (MODEL.md §3, §12).
fn ordered_pairs(p: &Preset, v: &mut Validator) {
    for ((pair, key), strict) in [
        (field!(p.vehicle.cargo_m3), false),
        (field!(p.feasibility.vehicle_life_years), false),
        (field!(p.feasibility.breakeven_battery_cny_kwh), true),
        (field!(p.feasibility.breakeven_sc_cny_kwh), true),
    ] {
        let ok = if strict {
            pair[0] < pair[1]
        } else {
            pair[0] <= pair[1]
        };
        if !ok {
            v.fail(
                key,
                format!(
                    "[{}, {}] must be (min, max), min {} max",
                    Num(pair[0]),
                    Num(pair[1]),
                    if strict { "below" } else { "at most" }
                ),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sedan() -> Preset {
        Preset::load("sedan").unwrap()
    }

    fn keys(p: &Preset) -> Vec<String> {
        p.problems().into_iter().map(|p| p.key).collect()
    }

    #[test]
    fn builtins_have_no_problem() {
        for n in super::super::builtin_names() {
            assert_eq!(Preset::load(n).unwrap().problems(), vec![], "{n}");
        }
    }

    #[test]
    fn ocv_shape() {
        let mut p = sedan();
        p.battery_cell.ocv_v.reverse();
        assert!(
            keys(&p).contains(&"battery_cell.ocv_v[1]".to_string()),
            "{:?}",
            keys(&p)
        );
        let mut p = sedan();
        p.battery_cell.ocv_soc[0] = 0.02;
        p.battery_cell.ocv_soc.pop();
        assert_eq!(
            keys(&p),
            [
                "battery_cell.ocv_v",
                "battery_cell.ocv_soc[0]",
                "battery_cell.ocv_soc[12]"
            ]
        );
        let mut p = sedan();
        p.battery_cell.ocv_soc.swap(3, 4);
        assert_eq!(keys(&p), ["battery_cell.ocv_soc[4]"]);
        let mut p = sedan();
        p.battery_cell.ocv_soc = vec![0.0];
        p.battery_cell.ocv_v = vec![3.0];
        assert_eq!(keys(&p), ["battery_cell.ocv_soc"]);
    }

    #[test]
    fn gears_fall_strictly() {
        let mut p = Preset::load("truck").unwrap();
        p.vehicle.amt_ratios[2] = 3.0;
        assert_eq!(keys(&p), ["vehicle.amt_ratios[2]"]);
    }

    #[test]
    fn era_names() {
        let mut p = sedan();
        // renaming "2030+" also leaves the sensitivity's solid-state era without its era
        let ssb = "feasibility.sensitivity_ssb_era";
        p.prices.era[2].name = "2026".into();
        assert_eq!(keys(&p), ["prices.era[2].name", ssb]);
        p.prices.era[2].name = "../x".into();
        assert_eq!(keys(&p), ["prices.era[2].name", ssb]);
        p.feasibility.sensitivity_ssb_era = "2030".into();
        assert_eq!(keys(&p), ["prices.era[2].name"]);
        p.prices.era.clear();
        assert_eq!(keys(&p), ["prices.era", "prices.default_era", ssb]);
    }

    #[test]
    fn dp_lists_in_the_window() {
        let mut p = sedan();
        p.dp.soc0 = vec![0.5, 0.4, 0.5];
        p.dp.soc_final = 0.45;
        p.dp.soc_final_tol = 0.6;
        p.dp.control_points = 250;
        assert_eq!(
            keys(&p),
            [
                "dp.soc_final_tol",
                "dp.soc_final",
                "dp.soc0[1]",
                "dp.soc0[2]",
                "dp.control_points"
            ]
        );
        p.dp.soc0.clear();
        assert!(keys(&p).contains(&"dp.soc0".to_string()));
    }

    #[test]
    fn score_directions() {
        let mut p = sedan();
        p.feasibility.cost_reduction_pct = [70.0, 0.0];
        p.feasibility.mass_ratio_pct = [0.0, 20.0];
        assert_eq!(
            keys(&p),
            [
                "feasibility.cost_reduction_pct",
                "feasibility.mass_ratio_pct"
            ]
        );
    }

    #[test]
    fn pairs_are_min_first() {
        let mut p = sedan();
        p.vehicle.cargo_m3 = [0.6, 0.4];
        p.feasibility.vehicle_life_years = [15.0, 15.0];
        p.feasibility.breakeven_sc_cny_kwh = [900.0, 900.0];
        assert_eq!(
            keys(&p),
            ["vehicle.cargo_m3", "feasibility.breakeven_sc_cny_kwh"]
        );
    }

    #[test]
    fn aging_must_stay_finite_at_the_pack_limit() {
        let mut p = sedan();
        p.battery.cell_ah = 0.1;
        assert_eq!(keys(&p), ["battery.cell_ah"]);
        // each key in its range, together beyond the law: a hot cell with a steep C-rate term
        let mut p = sedan();
        p.aging.c_rate_j_mol = 1e5;
        assert_eq!(keys(&p), ["battery.cell_ah"]);
        let msg = format!("{:?}", p.problems()[0].problem);
        assert!(msg.contains("must be at least 6"), "{msg}");
        let mut p = sedan();
        p.battery_cell.r_cell_ohm = 1e-6;
        assert_eq!(keys(&p), ["battery.cell_ah"]);
        let msg = format!("{:?}", p.problems()[0].problem);
        assert!(
            msg.contains("no cell size up to 2000 Ah is enough"),
            "{msg}"
        );
        // no aging at all (rate multiplier 0) passes unless exp overflows (0·inf is NaN)
        let mut p = sedan();
        p.aging.rate_multiplier = 0.0;
        assert!(keys(&p).is_empty());
        p.battery.cell_ah = 0.01;
        assert_eq!(keys(&p), ["battery.cell_ah"]);
    }

    #[test]
    fn name_is_a_file_name() {
        let mut p = sedan();
        p.name = "../../etc".into();
        assert_eq!(keys(&p), ["name"]);
    }
}
