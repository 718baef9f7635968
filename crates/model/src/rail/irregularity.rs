//! Rail irregularity: a measured height profile, a random profile from a one-sided PSD
//! (seeded), and support-height scatter from span to span. Heights are positive
//! downward like every displacement in the model; the brush rides on deflection plus
//! irregularity.
//!
//! PSD convention: one-sided in spatial angular frequency Ω (rad/m), so that the
//! variance is `∫₀^∞ S(Ω) dΩ` (m²); S in m²/(rad/m).

use nalgebra::Complex;

use super::RailError;
use super::fft::fft;
use crate::units::{Kind, parse_quantity};

/// Feet in metres (the FRA spectra are written in inches and rad/ft).
const FOOT: f64 = 0.3048;
/// Inches in metres.
const INCH: f64 = 0.0254;

/// FRA track classes 1..=6, vertical profile: `A_v` (in²·rad/ft), `Ω_c` = 0.8245 rad/ft.
///
/// As tabulated from Hamid & Yang (1981) in Garg & Dukkipati, *Dynamics of Railway
/// Vehicle Systems* (1984), ch. 6; see `docs/continuous-rail.md`.
pub const FRA_VERTICAL_AV: [f64; 6] = [1.2107, 1.0181, 0.6816, 0.5376, 0.2095, 0.0339];
/// FRA break frequency `Ω_c`, rad/ft.
pub const FRA_OMEGA_C: f64 = 0.8245;
/// FRA spectrum constant `k`.
pub const FRA_K: f64 = 0.25;

/// A one-sided spatial PSD of rail height.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Psd {
    /// FRA class `1..=6` vertical profile: `S(Ω) = k A_v Ω_c² / (Ω² (Ω² + Ω_c²))`.
    FraClass(u8),
    /// `S(Ω) = a (Ω/Ω₀)^(−exponent)`, `a` in m²/(rad/m), `Ω₀` in rad/m.
    PowerLaw {
        /// Level at `Ω₀`, m²/(rad/m).
        a: f64,
        /// Reference frequency, rad/m.
        omega0: f64,
        /// Slope exponent (2–4 for track).
        exponent: f64,
    },
}

impl Psd {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), RailError> {
        match *self {
            Psd::FraClass(c) if (1..=6).contains(&c) => Ok(()),
            Psd::FraClass(c) => Err(RailError::Irregularity(format!(
                "FRA track class {c}: 1..=6"
            ))),
            Psd::PowerLaw {
                a,
                omega0,
                exponent,
            } => {
                if !(a.is_finite() && a > 0.0 && a < 1.0) {
                    return Err(RailError::Irregularity(format!(
                        "power-law level {a} m²/(rad/m): must be in (0, 1)"
                    )));
                }
                if !(omega0.is_finite() && omega0 > 0.0 && omega0 < 1e3) {
                    return Err(RailError::Irregularity(format!(
                        "power-law reference frequency {omega0} rad/m: must be in (0, 1000)"
                    )));
                }
                if !(exponent.is_finite() && (0.0..=6.0).contains(&exponent)) {
                    return Err(RailError::Irregularity(format!(
                        "power-law exponent {exponent}: must be in 0..=6"
                    )));
                }
                Ok(())
            }
        }
    }

    /// `S(Ω)`, m²/(rad/m), for `Ω` in rad/m.
    pub fn density(&self, omega: f64) -> f64 {
        match *self {
            Psd::FraClass(c) => {
                let av = FRA_VERTICAL_AV[(c as usize).clamp(1, 6) - 1];
                let w = omega * FOOT; // rad/ft
                let wc = FRA_OMEGA_C;
                let s_in2_per_rad_ft = FRA_K * av * wc * wc / (w * w * (w * w + wc * wc));
                // S dΩ is a variance: in² → m², and d(rad/ft) = FOOT · d(rad/m).
                s_in2_per_rad_ft * INCH * INCH * FOOT
            }
            Psd::PowerLaw {
                a,
                omega0,
                exponent,
            } => a * (omega / omega0).powf(-exponent),
        }
    }
}

/// Wavelength band a random profile is generated in, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Band {
    /// Shortest wavelength, m.
    pub min_wavelength: f64,
    /// Longest wavelength, m.
    pub max_wavelength: f64,
}

impl Band {
    /// `(Ω_min, Ω_max)`, rad/m.
    pub fn omegas(&self) -> (f64, f64) {
        let tau = 2.0 * std::f64::consts::PI;
        (tau / self.max_wavelength, tau / self.min_wavelength)
    }
}

/// SplitMix64: a seeded, counter-friendly generator (no dependency, reproducible).
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Generator from a seed.
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1].
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Two independent standard normals (Box–Muller).
    pub fn normal_pair(&mut self) -> (f64, f64) {
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * self.uniform()).sin_cos();
        (r * c, r * s)
    }
}

/// Heights on a uniform grid, periodic or held constant past the ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Position of sample 0, m.
    pub x0: f64,
    /// Sample spacing, m.
    pub dx: f64,
    /// Heights, m, positive downward.
    pub heights: Vec<f64>,
    /// Wrap around (a generated profile is one period of a periodic signal).
    pub periodic: bool,
}

impl Grid {
    /// Height and slope at `x` (linear interpolation).
    #[inline]
    pub fn at(&self, x: f64) -> (f64, f64) {
        let n = self.heights.len();
        let t = (x - self.x0) / self.dx;
        let (i, f) = if self.periodic {
            let t = t.rem_euclid(n as f64);
            let i = (t.floor() as usize).min(n - 1);
            (i, t - i as f64)
        } else {
            if t <= 0.0 {
                return (self.heights[0], 0.0);
            }
            if t >= (n - 1) as f64 {
                return (self.heights[n - 1], 0.0);
            }
            let i = t.floor() as usize;
            (i, t - i as f64)
        };
        let a = self.heights[i];
        let b = self.heights[if i + 1 == n { 0 } else { i + 1 }];
        (a + (b - a) * f, (b - a) / self.dx)
    }
}

/// One random profile from `psd` in `band`, covering at least `length` m at spacing `dx`.
///
/// Gaussian Fourier coefficients with `E|c_k|² = 2 S(Ω_k) ΔΩ` on the grid `Ω_k = k ΔΩ`,
/// `ΔΩ = 2π/(n dx)` with `n` the next power of two: one period of a stationary Gaussian
/// process whose one-sided PSD is `psd` inside the band and zero outside.
pub fn generate(psd: &Psd, band: Band, length: f64, dx: f64, seed: u64) -> Result<Grid, RailError> {
    psd.validate()?;
    if !(dx.is_finite() && dx > 1e-4 && dx <= 1.0) {
        return Err(RailError::Irregularity(format!(
            "profile spacing {dx} m: 0.1 mm..=1 m"
        )));
    }
    if !(length.is_finite() && length > 0.0 && length / dx <= (1u64 << 24) as f64) {
        return Err(RailError::Irregularity(format!(
            "profile length {length} m at spacing {dx} m: at most 2^24 samples"
        )));
    }
    let (lo, hi) = band.omegas();
    let nyquist = std::f64::consts::PI / dx;
    if !(band.min_wavelength.is_finite()
        && band.max_wavelength.is_finite()
        && band.min_wavelength > 0.0
        && band.min_wavelength < band.max_wavelength
        && hi <= nyquist
        && band.max_wavelength <= 10_000.0)
    {
        return Err(RailError::Irregularity(format!(
            "wavelength band {}..{} m: need 2·spacing ({} m) ≤ shortest < longest ≤ 10 km",
            band.min_wavelength,
            band.max_wavelength,
            2.0 * dx
        )));
    }
    let n = ((length / dx).ceil() as usize).max(2).next_power_of_two();
    let d_omega = 2.0 * std::f64::consts::PI / (n as f64 * dx);
    let mut rng = SplitMix64::new(seed);
    let mut x = vec![Complex::new(0.0, 0.0); n];
    for k in 1..n / 2 {
        let (a, b) = rng.normal_pair();
        let omega = k as f64 * d_omega;
        if omega < lo || omega > hi {
            continue;
        }
        // c_k = sqrt(S ΔΩ)(a + ib): E|c_k|² = 2 S ΔΩ; x_j = Σ Re(c_k e^{iΩ_k x_j}).
        let amp = (psd.density(omega) * d_omega).sqrt();
        let c = Complex::new(a * amp, b * amp) * 0.5;
        x[k] = c;
        x[n - k] = c.conj();
    }
    fft(&mut x, true);
    Ok(Grid {
        x0: 0.0,
        dx,
        heights: x.iter().map(|c| c.re).collect(),
        periodic: true,
    })
}

/// One-sided PSD estimate (Welch, Hann windows, half overlap), m²/(rad/m), at the
/// segment's bins `Ω_k = 2πk/(segment dx)`, `k = 1..segment/2`.
pub fn welch_psd(samples: &[f64], dx: f64, segment: usize) -> Vec<(f64, f64)> {
    assert!(segment.is_power_of_two() && segment <= samples.len());
    let pi = std::f64::consts::PI;
    let w: Vec<f64> = (0..segment)
        .map(|j| 0.5 - 0.5 * (2.0 * pi * j as f64 / segment as f64).cos())
        .collect();
    let u: f64 = w.iter().map(|v| v * v).sum();
    let mut acc = vec![0.0; segment / 2 + 1];
    let mut count = 0usize;
    let mut buf = vec![Complex::new(0.0, 0.0); segment];
    let mut start = 0;
    while start + segment <= samples.len() {
        for j in 0..segment {
            buf[j] = Complex::new(samples[start + j] * w[j], 0.0);
        }
        fft(&mut buf, false);
        for (k, a) in acc.iter_mut().enumerate() {
            *a += buf[k].norm_sqr();
        }
        count += 1;
        start += segment / 2;
    }
    (1..segment / 2)
        .map(|k| {
            let omega = 2.0 * pi * k as f64 / (segment as f64 * dx);
            (omega, dx * acc[k] / (pi * u * count as f64))
        })
        .collect()
}

/// Support-height scatter: support `j` sits `σ·N_j` low (seeded, independent per support);
/// the span between two supports is offset linearly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportScatter {
    /// Standard deviation of the support heights, m.
    pub sigma: f64,
    /// Span length, m.
    pub span: f64,
    /// Seed.
    pub seed: u64,
}

impl SupportScatter {
    /// Height of global support `j`, m (a pure function of seed and index: any span, any order).
    pub fn support_height(&self, j: i64) -> f64 {
        let mut r = SplitMix64::new(self.seed ^ (j as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93));
        self.sigma * r.normal_pair().0
    }

    /// Height and slope at track position `x`.
    #[inline]
    pub fn at(&self, x: f64) -> (f64, f64) {
        let t = x / self.span;
        let j = t.floor();
        let f = t - j;
        let a = self.support_height(j as i64);
        let b = self.support_height(j as i64 + 1);
        (a + (b - a) * f, (b - a) / self.span)
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), RailError> {
        if !(self.sigma.is_finite() && (0.0..=0.05).contains(&self.sigma)) {
            return Err(RailError::Irregularity(format!(
                "support-height scatter σ = {} m: 0..=0.05 m",
                self.sigma
            )));
        }
        Ok(())
    }
}

/// Measured or generated track heights, as a piecewise-linear function.
#[derive(Clone, Debug, PartialEq)]
pub enum Track {
    /// Uniform grid (generated, or a measured profile resampled).
    Grid(Grid),
    /// Measured (position, height) points, m; held constant past the ends.
    Points(Vec<(f64, f64)>),
}

/// Everything the brush of one rail rides on besides the rail's deflection.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RailProfile {
    /// Track height profile.
    pub track: Option<Track>,
    /// Support-height scatter.
    pub scatter: Option<SupportScatter>,
}

impl RailProfile {
    /// Height (m, positive down) and slope at track position `x`.
    #[inline]
    pub fn at(&self, x: f64) -> (f64, f64) {
        let (mut h, mut s) = match &self.track {
            None => (0.0, 0.0),
            Some(Track::Grid(g)) => g.at(x),
            Some(Track::Points(p)) => points_at(p, x),
        };
        if let Some(sc) = &self.scatter {
            let (a, b) = sc.at(x);
            h += a;
            s += b;
        }
        (h, s)
    }
}

fn points_at(p: &[(f64, f64)], x: f64) -> (f64, f64) {
    if x <= p[0].0 {
        return (p[0].1, 0.0);
    }
    let last = p[p.len() - 1];
    if x >= last.0 {
        return (last.1, 0.0);
    }
    let k = p.partition_point(|&(xk, _)| xk <= x);
    let (x0, h0) = p[k - 1];
    let (x1, h1) = p[k];
    let slope = (h1 - h0) / (x1 - x0);
    (h0 + slope * (x - x0), slope)
}

/// Unit of a header column such as `position_m`, `height (mm)`, `time [s]`.
fn column_unit(name: &str) -> Option<String> {
    let name = name.trim();
    if let Some(open) = name.find(['(', '[']) {
        // The closing bracket after the opening one (`)(` has none: no unit).
        let inner = &name[open + 1..];
        let close = inner.rfind([')', ']'])?;
        return Some(inner[..close].trim().to_string());
    }
    let (_, unit) = name.split_once('_')?;
    Some(unit.to_string())
}

/// Parse a two-column CSV with units in the header (`x_m,height_mm`); the first column
/// must strictly increase. Errors carry the 1-based line.
pub fn parse_two_columns(
    text: &str,
    kinds: [(Kind, &str); 2],
) -> Result<Vec<(f64, f64)>, (usize, String)> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hline, header) = lines.next().ok_or((0, "empty file".to_string()))?;
    let cols: Vec<&str> = header.split(',').collect();
    if cols.len() != 2 {
        return Err((
            hline,
            format!(
                "header `{header}`: expected two columns, {} and {}, with units (e.g. `{}_m,{}_mm`)",
                kinds[0].1, kinds[1].1, kinds[0].1, kinds[1].1
            ),
        ));
    }
    let mut scale = [0.0; 2];
    for c in 0..2 {
        let u = column_unit(cols[c]).ok_or((
            hline,
            format!(
                "column `{}`: no unit; write e.g. `{}_m`",
                cols[c], kinds[c].1
            ),
        ))?;
        scale[c] = parse_quantity(&format!("1 {u}"), kinds[c].0)
            .map_err(|e| (hline, format!("column `{}`: {e}", cols[c])))?;
    }
    let mut points: Vec<(f64, f64)> = Vec::new();
    for (n, line) in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 2 {
            return Err((n, format!("`{line}`: expected two values")));
        }
        let mut v = [0.0; 2];
        for c in 0..2 {
            let s = f[c].trim();
            let x: f64 = s
                .parse()
                .map_err(|_| (n, format!("{} `{s}` is not a number", kinds[c].1)))?;
            if !x.is_finite() {
                return Err((n, format!("{} `{s}` is not finite", kinds[c].1)));
            }
            v[c] = x * scale[c];
        }
        if let Some(&(p, _)) = points.last()
            && v[0] <= p
        {
            return Err((
                n,
                format!("{} `{}` does not increase", kinds[0].1, f[0].trim()),
            ));
        }
        points.push((v[0], v[1]));
    }
    if points.len() < 2 {
        return Err((hline, "need at least two data rows".into()));
    }
    Ok(points)
}

/// A measured height profile from CSV text (`position_m,height_mm`; heights positive down).
pub fn parse_measured(text: &str) -> Result<Track, (usize, String)> {
    let p = parse_two_columns(text, [(Kind::Length, "position"), (Kind::Length, "height")])?;
    if let Some((n, _)) = p.iter().enumerate().find(|(_, (_, h))| h.abs() > 0.1) {
        return Err((0, format!("data row {}: height beyond ±0.1 m", n + 1)));
    }
    Ok(Track::Points(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_closing_bracket_before_the_opening_one_is_no_unit_not_a_panic() {
        // The speed-profile reader's bug (found by the fuzz harness) in this reader too.
        assert_eq!(column_unit(")("), None);
        assert_eq!(column_unit("height (mm)"), Some("mm".into()));
        assert!(parse_measured(")(,x_m\n0,0\n1,0\n").is_err());
    }

    #[test]
    fn fra_density_in_si_integrates_to_the_same_variance() {
        // ∫ S dΩ over a band must not depend on the unit system it is written in.
        let psd = Psd::FraClass(4);
        let (lo, hi) = (0.1, 5.0); // rad/m
        let n = 200_000;
        let si: f64 = (0..n)
            .map(|k| {
                let w = lo + (hi - lo) * (k as f64 + 0.5) / n as f64;
                psd.density(w) * (hi - lo) / n as f64
            })
            .sum();
        let (lo_ft, hi_ft) = (lo * FOOT, hi * FOOT);
        let imperial: f64 = (0..n)
            .map(|k| {
                let w = lo_ft + (hi_ft - lo_ft) * (k as f64 + 0.5) / n as f64;
                let wc = FRA_OMEGA_C;
                FRA_K * FRA_VERTICAL_AV[3] * wc * wc / (w * w * (w * w + wc * wc)) * (hi_ft - lo_ft)
                    / n as f64
            })
            .sum::<f64>()
            * INCH
            * INCH;
        assert!((si / imperial - 1.0).abs() < 1e-9, "{si} vs {imperial}");
    }

    #[test]
    fn support_scatter_is_continuous_and_seeded() {
        let s = SupportScatter {
            sigma: 1e-3,
            span: 3.81,
            seed: 7,
        };
        let l = 3.81;
        for j in -3..3 {
            let x = j as f64 * l;
            let left = s.at(x - 1e-9).0;
            let right = s.at(x + 1e-9).0;
            assert!((left - right).abs() < 1e-9);
            assert_eq!(s.at(x + 0.3), s.at(x + 0.3));
        }
        let other = SupportScatter { seed: 8, ..s };
        assert_ne!(s.support_height(1), other.support_height(1));
    }

    #[test]
    fn measured_profile_parses_units_and_refuses_bad_rows() {
        let t = parse_measured("position_m,height_mm\n0,0\n1,2\n2,-1\n").unwrap();
        let p = RailProfile {
            track: Some(t),
            scatter: None,
        };
        let (h, s) = p.at(0.5);
        assert!((h - 1e-3).abs() < 1e-15 && (s - 2e-3).abs() < 1e-15);
        assert!(parse_measured("position_m,height_mm\n0,0\n0,1\n").is_err());
        assert!(parse_measured("position,height\n0,0\n1,1\n").is_err());
        assert!(parse_measured("position_m,height_s\n0,0\n1,1\n").is_err());
    }
}
