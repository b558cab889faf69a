//! MODEL.md §9 sizing arithmetic checked against exact integer arithmetic from the paper's inputs,
//! and the paper's Table 4 pack physicals (which follow exactly from its chosen sizes).

use hess::config::Preset;
use hess::sizing::{candidate_configs, np_max, ns_range, pack_physicals};

/// (vehicle, Ns_bat, Np_bat, cell kg ×100, k_m ×100, cell volume ×1e6 m³) from MODEL.md §3.
const VEHICLES: [(&str, u64, u64, u64, u64, u64); 4] = [
    ("sedan", 118, 1, 300, 117, 1397),
    ("suv", 264, 1, 238, 118, 1109),
    ("bus", 180, 5, 210, 135, 979),
    ("truck", 240, 8, 210, 145, 979),
];

/// Exact rational evaluation of §9 with the default constants (4, 1, 1.35, 2.7, 0.3, 0.475, 1.15,
/// 5.32e-4, 1.25, k_vol,bat 0.75):
///   Ns ≥ 3.6·Ns_b/(4·1.35) = 2·Ns_b/3,  Ns ≤ 2.5·Ns_b/2.7 = 25·Ns_b/27,
///   Np,mass = 0.3·Ns_b·Np_b·m·k/(Ns·0.475·1.15) = 3·Ns_b·Np_b·M·K/(Ns·475·115),
///   Np,vol  = (Ns_b·Np_b·V·1e-6/0.75)/(Ns·665e-6) = 4·Ns_b·Np_b·V/(3·665·Ns).
fn exact(nsb: u64, npb: u64, m: u64, k: u64, v: u64) -> (u64, u64, Vec<(u64, u64)>) {
    let lo = (2 * nsb).div_ceil(3);
    let hi = 25 * nsb / 27;
    let np = (lo..=hi)
        .map(|ns| {
            let by_mass = 3 * nsb * npb * m * k / (ns * 475 * 115);
            let by_vol = 4 * nsb * npb * v / (3 * 665 * ns);
            (ns, by_mass.min(by_vol))
        })
        .collect();
    (lo, hi, np)
}

#[test]
fn ns_ranges_and_counts_match_exact_arithmetic() {
    for (name, nsb, npb, m, k, v) in VEHICLES {
        let p = Preset::load(name).unwrap();
        let (lo, hi, np) = exact(nsb, npb, m, k, v);
        assert_eq!(ns_range(&p), (lo as u32, hi as u32), "{name}");
        for (ns, n) in &np {
            assert_eq!(np_max(&p, *ns as u32) as u64, *n, "{name} Ns={ns}");
        }
        let count: u64 = np.iter().map(|(_, n)| n).sum();
        assert_eq!(candidate_configs(&p).len() as u64, count, "{name}");
    }
}

/// The exact-integer bounds (SUV 176, Bus 120, Truck 160) and the paper's Table 4 series counts as
/// the range maxima (109, 244, 166).
#[test]
fn ns_ranges_paper() {
    let r = |n| ns_range(&Preset::load(n).unwrap());
    assert_eq!(r("sedan"), (79, 109));
    assert_eq!(r("suv"), (176, 244));
    assert_eq!(r("bus"), (120, 166));
    assert_eq!(r("truck"), (160, 222));
}

/// Paper Table 4 physicals to the precision printed there.
#[test]
fn table4_physicals() {
    // (vehicle, size, Vmax V, Vmin V, C F, E kWh, mass kg, volume m³)
    let rows = [
        ("sedan", "109s1p", 294.3, 147.2, 27.52, 0.3597, 59.54, 0.072),
        ("suv", "244s1p", 658.8, 329.4, 12.30, 0.8052, 133.28, 0.162),
        ("bus", "166s1p", 448.2, 224.1, 18.07, 0.5478, 90.68, 0.110),
        ("truck", "200s5p", 540.0, 270.0, 75.00, 3.3, 546.25, 0.665),
    ];
    let close = |a: f64, b: f64, half_ulp: f64| (a - b).abs() <= half_ulp + 1e-9;
    for (v, sc, vmax, vmin, c, e, m, vol) in rows {
        let ph = pack_physicals(&Preset::load(v).unwrap(), sc.parse().unwrap());
        assert!(
            ph.within_ns_range && ph.within_np_max,
            "{v} {sc} is a candidate"
        );
        assert!(close(ph.v_max_v, vmax, 0.05), "{v} Vmax {}", ph.v_max_v);
        assert!(close(ph.v_min_v, vmin, 0.05), "{v} Vmin {}", ph.v_min_v);
        assert!(
            close(ph.capacitance_f, c, 0.005),
            "{v} C {}",
            ph.capacitance_f
        );
        assert!(
            close(ph.stored_energy_kwh, e, 0.00005),
            "{v} E {}",
            ph.stored_energy_kwh
        );
        assert!(close(ph.mass_kg, m, 0.005), "{v} m {}", ph.mass_kg);
        assert!(close(ph.volume_m3, vol, 0.0005), "{v} vol {}", ph.volume_m3);
    }
}
