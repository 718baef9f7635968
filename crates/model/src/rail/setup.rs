//! What a configuration selects beyond the report: the window, the rails' irregularity
//! (measured, or generated from a PSD at run time) and a vehicle heave profile. Pure
//! data and constructors; the files are read by the caller (config) and handed in parsed.

use std::sync::Arc;

use super::RailError;
use super::irregularity::{Band, Psd, RailProfile, SupportScatter, Track, generate};
use super::window::{VehicleHeave, WindowParams};

/// A random irregularity: a PSD in a wavelength band, sampled at `dx`, plus
/// support-height scatter `σ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IrregularitySpec {
    /// Spectrum.
    pub psd: Psd,
    /// Wavelength band, m.
    pub band: Band,
    /// Sample spacing, m.
    pub dx: f64,
    /// Support-height scatter σ, m (0: none).
    pub support_sigma: f64,
    /// Correlation coefficient between the two rails' profiles, 0..=1 (0: independent).
    pub correlation: f64,
}

/// Seed offset of the profile the two rails share when they are correlated.
const COMMON_STREAM: u64 = 0xC0AA_E1A7_ED00_0000;

impl IrregularitySpec {
    /// The two rails' profiles for run `seed` covering `length` m of track. The rails get
    /// independent streams `2·seed` and `2·seed + 1`; with a correlation `ρ > 0` each is
    /// `√ρ·c + √(1−ρ)·u` with a common profile `c` (same PSD, its own stream), so both
    /// keep the PSD and their correlation coefficient is `ρ`.
    pub fn profiles(
        &self,
        span: f64,
        length: f64,
        seed: u64,
    ) -> Result<[Option<Arc<RailProfile>>; 2], RailError> {
        let rho = self.correlation;
        if !(0.0..=1.0).contains(&rho) {
            return Err(RailError::Irregularity(format!(
                "correlation between the rails {rho}: 0..=1"
            )));
        }
        let common = if rho > 0.0 {
            Some(generate(
                &self.psd,
                self.band,
                length,
                self.dx,
                seed ^ COMMON_STREAM,
            )?)
        } else {
            None
        };
        let rail = |r: u64| -> Result<Option<Arc<RailProfile>>, RailError> {
            let s = seed.wrapping_mul(2).wrapping_add(r);
            let mut grid = generate(&self.psd, self.band, length, self.dx, s)?;
            if let Some(c) = &common {
                let (a, b) = (rho.sqrt(), (1.0 - rho).sqrt());
                for (h, hc) in grid.heights.iter_mut().zip(&c.heights) {
                    *h = a * hc + b * *h;
                }
            }
            let track = Track::Grid(grid);
            let scatter = scatter(self.support_sigma, span, s)?;
            Ok(Some(Arc::new(RailProfile {
                track: Some(track),
                scatter,
            })))
        };
        Ok([rail(0)?, rail(1)?])
    }
}

/// Support-height scatter for rail stream `s`, or none for `σ = 0`.
fn scatter(sigma: f64, span: f64, s: u64) -> Result<Option<SupportScatter>, RailError> {
    let sc = (sigma > 0.0).then_some(SupportScatter {
        sigma,
        span,
        seed: s ^ 0x5555_5555_5555_5555,
    });
    if let Some(sc) = &sc {
        sc.validate()?;
    }
    Ok(sc)
}

/// Where the rail surface's height comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum TrackSource {
    /// A smooth rail (the report).
    Smooth,
    /// A measured profile, the same on both rails.
    Measured(Arc<Track>),
    /// Generated from a PSD when the run starts (its length depends on the run).
    Random {
        /// Spectrum.
        psd: Psd,
        /// Wavelength band, m.
        band: Band,
        /// Sample spacing, m.
        dx: f64,
    },
}

/// The rails' irregularity: a track source plus support-height scatter, seeded.
#[derive(Clone, Debug, PartialEq)]
pub struct Irregularity {
    /// Track heights.
    pub track: TrackSource,
    /// Support-height scatter σ, m (0: none).
    pub support_sigma: f64,
    /// Seed of the random profile and the scatter.
    pub seed: u64,
    /// Correlation between the rails' random profiles, 0..=1 (a measured one is shared).
    pub correlation: f64,
}

impl Irregularity {
    /// A smooth rail on ideal supports.
    pub fn none() -> Irregularity {
        Irregularity {
            track: TrackSource::Smooth,
            support_sigma: 0.0,
            seed: 0,
            correlation: 0.0,
        }
    }

    /// True when the rail is smooth on ideal supports.
    pub fn is_none(&self) -> bool {
        self.track == TrackSource::Smooth && self.support_sigma == 0.0
    }

    /// The two rails' profiles covering `length` m of track from the start (`None` each
    /// for a smooth rail on ideal supports).
    pub fn profiles(
        &self,
        span: f64,
        length: f64,
    ) -> Result<[Option<Arc<RailProfile>>; 2], RailError> {
        if self.is_none() {
            return Ok([None, None]);
        }
        match &self.track {
            TrackSource::Random { psd, band, dx } => IrregularitySpec {
                psd: *psd,
                band: *band,
                dx: *dx,
                support_sigma: self.support_sigma,
                correlation: self.correlation,
            }
            .profiles(span, length, self.seed),
            other => {
                let rail = |r: u64| -> Result<Option<Arc<RailProfile>>, RailError> {
                    let s = self.seed.wrapping_mul(2).wrapping_add(r);
                    let track = match other {
                        TrackSource::Measured(t) => Some(Track::clone(t)),
                        _ => None,
                    };
                    Ok(Some(Arc::new(RailProfile {
                        track,
                        scatter: scatter(self.support_sigma, span, s)?,
                    })))
                };
                Ok([rail(0)?, rail(1)?])
            }
        }
    }
}

/// Largest vehicle heave accepted (profile or bus), m.
pub const MAX_HEAVE: f64 = 0.5;

/// The collectors' vehicle-side attachment over time: piecewise linear `(t, z)` points,
/// z positive down, held past the ends (zero velocity there).
#[derive(Clone, Debug, PartialEq)]
pub struct HeaveProfile {
    points: Vec<(f64, f64)>,
}

impl HeaveProfile {
    /// From `(time s, heave m)` points with strictly increasing times (at least two).
    pub fn new(points: Vec<(f64, f64)>) -> Result<HeaveProfile, RailError> {
        if points.len() < 2 {
            return Err(RailError::Irregularity(
                "heave profile: need at least two points".into(),
            ));
        }
        for w in points.windows(2) {
            if w[1].0.partial_cmp(&w[0].0) != Some(std::cmp::Ordering::Greater) {
                return Err(RailError::Irregularity(format!(
                    "heave profile: time {} s does not increase",
                    w[1].0
                )));
            }
        }
        if let Some(p) = points
            .iter()
            .find(|p| !p.1.is_finite() || p.1.abs() > MAX_HEAVE)
        {
            return Err(RailError::Irregularity(format!(
                "heave profile: {} m at {} s is beyond ±0.5 m",
                p.1, p.0
            )));
        }
        Ok(HeaveProfile { points })
    }

    /// Heave held over the step `[t0, t1]`: the mean displacement and the mean velocity
    /// (the profile's change over the step divided by its length).
    pub fn over(&self, t0: f64, t1: f64) -> VehicleHeave {
        let (z0, z1) = (self.at(t0), self.at(t1));
        VehicleHeave {
            disp: 0.5 * (z0 + z1),
            vel: if t1 > t0 { (z1 - z0) / (t1 - t0) } else { 0.0 },
        }
    }

    /// Heave at `t`, m.
    pub fn at(&self, t: f64) -> f64 {
        let p = &self.points;
        if t <= p[0].0 {
            return p[0].1;
        }
        let last = p[p.len() - 1];
        if t >= last.0 {
            return last.1;
        }
        let k = p.partition_point(|&(tk, _)| tk <= t);
        let (t0, z0) = p[k - 1];
        let (t1, z1) = p[k];
        z0 + (z1 - z0) * (t - t0) / (t1 - t0)
    }
}

/// A configuration's choice of the window model with everything it rides on.
#[derive(Clone, Debug, PartialEq)]
pub struct RailSetup {
    /// The window, support kind, joints, second collector, suspension.
    pub window: WindowParams,
    /// Rail irregularity.
    pub irregularity: Irregularity,
    /// Vehicle heave over time, if any.
    pub heave: Option<Arc<HeaveProfile>>,
    /// Heave comes from `VehicleMotion` frames on the bus (the real-time loop only).
    pub heave_from_bus: bool,
}

impl RailSetup {
    /// The window model with nothing beyond the report: one span, smooth, no heave.
    pub fn report() -> RailSetup {
        RailSetup {
            window: WindowParams::report(),
            irregularity: Irregularity::none(),
            heave: None,
            heave_from_bus: false,
        }
    }

    /// Track length a run covers, m: the profile's distance over `duration`, plus the second
    /// collector's spacing and two spans of margin (irregularity profiles must cover it).
    pub fn run_length(&self, span: f64, profile: &crate::SpeedProfile, duration: f64) -> f64 {
        let distance = profile.mean_speed(0.0, duration).abs() * duration;
        distance + self.window.second_collector.unwrap_or(0.0) + 2.0 * span
    }

    /// One line for summaries: support, window, collectors, heave, irregularity.
    pub fn describe(&self) -> String {
        let w = &self.window;
        let mut s = format!(
            "window, {} rail, {} + 1 + {} spans",
            match w.support {
                super::SupportKind::SimplySupported => "simply supported",
                super::SupportKind::Continuous => "continuous",
            },
            w.spans_behind,
            w.spans_ahead
        );
        if w.support == super::SupportKind::Continuous {
            s += &format!(", {} elements per span", w.elements_per_span);
        }
        if let Some(k) = w.joint_every {
            s += &format!(", a joint every {k} supports");
        }
        if let Some(d) = w.second_collector {
            s += &format!(", second collector {d:.3} m behind");
        }
        if w.suspension_stiffness > 0.0 {
            s += &format!(", suspension {:.1} N/m", w.suspension_stiffness);
        }
        s += match (&self.heave, self.heave_from_bus) {
            (_, true) => ", heave from VehicleMotion frames",
            (Some(_), _) => ", heave from a profile",
            (None, _) => "",
        };
        let i = &self.irregularity;
        match &i.track {
            TrackSource::Smooth => {}
            TrackSource::Measured(_) => s += ", measured irregularity",
            TrackSource::Random { psd, band, dx } => {
                s += &format!(
                    ", random irregularity {psd:?} {}–{} m at {dx} m, seed {}, correlation {}",
                    band.min_wavelength, band.max_wavelength, i.seed, i.correlation
                )
            }
        }
        if i.support_sigma > 0.0 {
            s += &format!(
                ", support scatter σ {} mm (seed {})",
                i.support_sigma * 1e3,
                i.seed
            );
        }
        s
    }

    /// Heave over the step `[t0, t1]` (zero without a profile).
    pub fn heave_over(&self, t0: f64, t1: f64) -> VehicleHeave {
        self.heave
            .as_ref()
            .map_or(VehicleHeave::default(), |h| h.over(t0, t1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heave_profile_interpolates_and_holds_its_ends() {
        let h = HeaveProfile::new(vec![(0.0, 0.0), (1.0, 0.01), (2.0, 0.01)]).unwrap();
        assert_eq!(h.at(-1.0), 0.0);
        assert!((h.at(0.5) - 0.005).abs() < 1e-15);
        assert_eq!(h.at(5.0), 0.01);
        let s = h.over(0.25, 0.75);
        assert!((s.disp - 0.005).abs() < 1e-15 && (s.vel - 0.01).abs() < 1e-12);
        assert!(HeaveProfile::new(vec![(0.0, 0.0), (0.0, 1e-3)]).is_err());
        assert!(HeaveProfile::new(vec![(0.0, 0.0), (1.0, 0.6)]).is_err());
    }

    #[test]
    fn a_smooth_setup_has_no_profiles_and_scatter_alone_has_no_track() {
        assert_eq!(
            Irregularity::none().profiles(3.81, 100.0).unwrap(),
            [None, None]
        );
        let i = Irregularity {
            support_sigma: 1e-3,
            seed: 3,
            ..Irregularity::none()
        };
        let [a, b] = i.profiles(3.81, 100.0).unwrap();
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!(a.track.is_none() && a.scatter.is_some());
        assert_ne!(a.at(3.81 * 2.0).0, b.at(3.81 * 2.0).0);
    }
}
