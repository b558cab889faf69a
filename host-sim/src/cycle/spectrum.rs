//! The load-frequency metric of MODEL.md §13: the spectral centroid of the demand power from a
//! Welch PSD estimate, equivalent to `scipy.signal.welch(x, fs=1, nperseg=256)`.

use rustfft::{num_complex::Complex, FftPlanner};

/// Welch segment length of MODEL.md §13.
pub const WELCH_SEGMENT: usize = 256;

/// Why a spectrum could not be computed.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum SpectrumError {
    #[error("the series has {len} sample(s); a spectrum needs at least 2")]
    TooShort { len: usize },
    #[error("sample {index} is {value}; a spectrum needs finite values")]
    NonFinite { index: usize, value: f64 },
    #[error("Welch segment length must be at least 1")]
    ZeroSegment,
    #[error(
        "the series has no fluctuating power (it is constant); the spectral centroid is undefined"
    )]
    NoPower,
    #[error("the series is too large in magnitude: its power spectrum overflows f64")]
    Overflow,
}

/// A one-sided power spectral density estimate of a 1 Hz series.
#[derive(Debug, Clone, PartialEq)]
pub struct WelchPsd {
    /// Bin frequencies k/nperseg, Hz, k = 0 … nperseg/2.
    pub freq_hz: Vec<f64>,
    /// One-sided density, (unit of x)²/Hz.
    pub psd: Vec<f64>,
    /// Segment length actually used (the series length if it is shorter than requested).
    pub nperseg: usize,
    /// Number of averaged segments.
    pub segments: usize,
}

/// Welch PSD of a series sampled at 1 Hz, with scipy's defaults for `scipy.signal.welch(x,
/// fs=1, nperseg=nperseg)`: periodic Hann window, 50 % overlap (`nperseg/2`, rounded down),
/// each segment's mean removed, no padding (trailing samples that do not fill a segment are
/// dropped), one-sided density scaled by 1/(fs·Σw²) with the non-DC, non-Nyquist bins doubled,
/// segments averaged by their mean. Like scipy, a series shorter than `nperseg` is analysed as
/// one segment of its own length.
pub fn welch_psd(x: &[f64], nperseg: usize) -> Result<WelchPsd, SpectrumError> {
    if nperseg == 0 {
        return Err(SpectrumError::ZeroSegment);
    }
    if x.len() < 2 {
        return Err(SpectrumError::TooShort { len: x.len() });
    }
    if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(SpectrumError::NonFinite { index, value });
    }
    let n = nperseg.min(x.len());
    let step = n - n / 2;
    let segments = (x.len() - n) / step + 1;
    // Periodic ("DFT-even") Hann window, scipy.signal.get_window("hann", n).
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        .collect();
    let scale = 1.0 / window.iter().map(|w| w * w).sum::<f64>();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(n);
    let bins = n / 2 + 1;
    let mut psd = vec![0.0; bins];
    let mut buffer = vec![Complex::new(0.0, 0.0); n];
    for s in 0..segments {
        let seg = &x[s * step..s * step + n];
        let mean = seg.iter().sum::<f64>() / n as f64;
        for ((b, &v), &w) in buffer.iter_mut().zip(seg).zip(&window) {
            *b = Complex::new((v - mean) * w, 0.0);
        }
        fft.process(&mut buffer);
        for (p, b) in psd.iter_mut().zip(&buffer) {
            *p += b.norm_sqr();
        }
    }
    for (k, p) in psd.iter_mut().enumerate() {
        let one_sided = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
            1.0
        } else {
            2.0
        };
        *p *= one_sided * scale / segments as f64;
    }
    let freq_hz = (0..bins).map(|k| k as f64 / n as f64).collect();
    Ok(WelchPsd {
        freq_hz,
        psd,
        nperseg: n,
        segments,
    })
}

/// MODEL.md §13: spectral centroid f_c = Σ f·PSD / Σ PSD of the Welch PSD (Hann 256, 50 %
/// overlap, per-segment mean removed, one-sided density, `scipy.signal.welch(P_d, fs=1,
/// nperseg=256)`), DC bin excluded, in mHz. Series shorter than 256 samples use one segment of
/// their own length, as scipy does. A constant series (non-DC power below 1e-24 of the mean
/// square, i.e. rounding noise) has no centroid and is an error, as are fewer than 2 samples,
/// non-finite samples and magnitudes whose power overflows f64.
pub fn spectral_centroid_mhz(p_d_w: &[f64]) -> Result<f64, SpectrumError> {
    let w = welch_psd(p_d_w, WELCH_SEGMENT)?;
    let power: f64 = w.psd[1..].iter().sum();
    let weighted: f64 = w.freq_hz[1..]
        .iter()
        .zip(&w.psd[1..])
        .map(|(f, p)| f * p)
        .sum();
    let mean_square = p_d_w.iter().map(|v| v * v).sum::<f64>() / p_d_w.len() as f64;
    // Σ PSD·Δf (Δf = 1/nperseg) is about the segment variance.
    if !(power.is_finite() && weighted.is_finite() && mean_square.is_finite()) {
        return Err(SpectrumError::Overflow);
    }
    let fluctuating = power / w.nperseg as f64 > 1e-24 * mean_square;
    if !fluctuating {
        return Err(SpectrumError::NoPower);
    }
    Ok(1000.0 * weighted / power)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn sinusoid_at_a_bin_frequency_has_its_centroid_there() {
        // 10 cycles per 256-sample segment: Hann leaks symmetrically into bins 9 and 11 only,
        // and every segment (starting at multiples of 128) holds whole cycles, so its mean is 0.
        for len in [256usize, 1024, 1313] {
            let x: Vec<f64> = (0..len)
                .map(|i| 5e4 * (2.0 * PI * 10.0 * i as f64 / 256.0).sin())
                .collect();
            let fc = spectral_centroid_mhz(&x).unwrap();
            assert!(rel(fc, 1000.0 * 10.0 / 256.0) < 1e-9, "{len}: {fc}");
        }
    }

    #[test]
    fn parseval_holds_for_one_segment() {
        // Σ psd·Δf equals the windowed, mean-removed power normalised by Σw² (one segment).
        let x: Vec<f64> = (0..256).map(|i| ((i * 37 % 101) as f64).sqrt()).collect();
        let w = welch_psd(&x, 256).unwrap();
        assert_eq!(w.segments, 1);
        let mean = x.iter().sum::<f64>() / 256.0;
        let win: Vec<f64> = (0..256)
            .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / 256.0).cos())
            .collect();
        let energy: f64 = x
            .iter()
            .zip(&win)
            .map(|(v, w)| ((v - mean) * w).powi(2))
            .sum();
        let s2: f64 = win.iter().map(|w| w * w).sum();
        let total: f64 = w.psd.iter().sum::<f64>() / 256.0;
        // The one-sided doubling counts each ± pair once, so the sum equals the two-sided one.
        assert!(
            rel(total, energy / s2) < 1e-12,
            "{total} vs {}",
            energy / s2
        );
    }

    /// The deterministic test signal of the scipy reference below.
    fn reference_signal(len: usize) -> Vec<f64> {
        (0..len)
            .map(|i| {
                let n = i as f64;
                1000.0 * (0.05 * n).sin()
                    + 300.0 * (0.7 * n + 1.0).cos()
                    + 50.0 * (i % 7) as f64
                    + 2.0 * n
            })
            .collect()
    }

    #[test]
    fn matches_scipy_welch_on_a_synthetic_signal() {
        // Produced with numpy 2.4.6 / scipy 1.17.1:
        //   n = np.arange(L); x = 1000*np.sin(0.05*n) + 300*np.cos(0.7*n+1) + 50*(n%7) + 2*n
        //   f, p = scipy.signal.welch(x, fs=1, nperseg=256)
        //   fc = 1000 * (f[1:]*p[1:]).sum() / p[1:].sum()
        // (L, fc in mHz, psd[1], psd[40], psd[128]) for L = 1000 (6 segments, 104 samples
        // dropped) and L = 100 (shorter than 256: one 100-sample segment, psd[1], psd[40], psd[50]).
        let cases: [(usize, f64, [f64; 3]); 2] = [
            (1000, REF_1000_FC, REF_1000_PSD),
            (100, REF_100_FC, REF_100_PSD),
        ];
        for (len, fc_ref, psd_ref) in cases {
            let x = reference_signal(len);
            let fc = spectral_centroid_mhz(&x).unwrap();
            assert!(rel(fc, fc_ref) < 1e-9, "L={len}: {fc} vs {fc_ref}");
            let w = welch_psd(&x, 256).unwrap();
            let last = w.psd.len() - 1;
            for (k, want) in [1, 40, last].into_iter().zip(psd_ref) {
                assert!(
                    rel(w.psd[k], want) < 1e-9,
                    "L={len} bin {k}: {} vs {want}",
                    w.psd[k]
                );
            }
        }
    }

    #[test]
    fn matches_scipy_on_the_cltc_p_speed_trace() {
        // Produced with scipy 1.17.1: x = speed_kmh column of cycles/cltc_p.csv (1801 samples),
        // 1000 * Σ f·p / Σ p over f[1:], with f, p = scipy.signal.welch(x, fs=1, nperseg=256).
        let c = crate::cycle::Cycle::builtin("cltc_p").unwrap();
        let fc = spectral_centroid_mhz(&c.speed_kmh).unwrap();
        assert!(
            rel(fc, REF_CLTC_SPEED_FC) < 1e-9,
            "{fc} vs {REF_CLTC_SPEED_FC}"
        );
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        assert_eq!(
            spectral_centroid_mhz(&[]),
            Err(SpectrumError::TooShort { len: 0 })
        );
        assert_eq!(
            spectral_centroid_mhz(&[1.0]),
            Err(SpectrumError::TooShort { len: 1 })
        );
        let mut x = reference_signal(300);
        x[17] = f64::NAN;
        assert!(matches!(
            spectral_centroid_mhz(&x),
            Err(SpectrumError::NonFinite { index: 17, .. })
        ));
        x[17] = f64::NEG_INFINITY;
        assert!(matches!(
            spectral_centroid_mhz(&x),
            Err(SpectrumError::NonFinite { index: 17, .. })
        ));
        assert_eq!(
            spectral_centroid_mhz(&[0.1; 700]),
            Err(SpectrumError::NoPower)
        );
        assert_eq!(
            spectral_centroid_mhz(&[0.0; 300]),
            Err(SpectrumError::NoPower)
        );
        assert_eq!(welch_psd(&[1.0, 2.0], 0), Err(SpectrumError::ZeroSegment));
        let huge: Vec<f64> = reference_signal(300).iter().map(|v| v * 1e300).collect();
        assert_eq!(spectral_centroid_mhz(&huge), Err(SpectrumError::Overflow));
        // Two samples still have a Nyquist bin: centroid 0.5 Hz.
        assert!(rel(spectral_centroid_mhz(&[1.0, 2.0]).unwrap(), 500.0) < 1e-12);
    }

    const REF_1000_FC: f64 = 18.659452609246852;
    const REF_1000_PSD: [f64; 3] = [28851130.614942882, 80.60740519053077, 0.0003029529123652285];
    const REF_100_FC: f64 = 31.258960117672693;
    const REF_100_PSD: [f64; 3] = [23251435.59799608, 4.019402314005573, 0.013584165811247464];
    const REF_CLTC_SPEED_FC: f64 = 9.995273601080017;
}

#[cfg(test)]
mod proptests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 128, rng_seed: proptest::test_runner::RngSeed::Fixed(11), ..ProptestConfig::default() })]

        /// Any finite series gives a centroid inside (0, Nyquist] or a typed error; never a panic.
        #[test]
        fn centroid_is_within_the_band_or_an_error(x in proptest::collection::vec(-1e6f64..1e6, 0..700)) {
            match spectral_centroid_mhz(&x) {
                Ok(fc) => prop_assert!(fc > 0.0 && fc <= 500.0 + 1e-9, "{}", fc),
                Err(e) => prop_assert!(matches!(e, SpectrumError::TooShort { .. } | SpectrumError::NoPower), "{}", e),
            }
        }
    }
}
