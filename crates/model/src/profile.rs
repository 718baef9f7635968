//! Speed profiles: CSV of time and speed with units in the header, linear interpolation.
//!
//! ```text
//! time_s,speed_mph        # or: time (s), speed (km/h)   — any time and speed unit
//! 0,0
//! 30,300
//! ```
//! Lines starting with `#` and blank lines are skipped. Times must increase.

use crate::units::{Kind, Sign, UnitError, unit_scale};

/// Why points do not make a profile.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PointsError {
    /// No points at all.
    #[error("no points")]
    Empty,
    /// A time out of range (s).
    #[error("time {0} s: {1}")]
    Time(f64, UnitError),
    /// A speed out of range (m/s).
    #[error("speed {0} m/s: {1}")]
    Speed(f64, UnitError),
    /// A time not after the one before it (s).
    #[error("time {0} does not increase after {1}")]
    NotIncreasing(f64, f64),
}

/// A piecewise-linear speed profile, SI (s, m/s).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SpeedProfile {
    points: Vec<(f64, f64)>,
}

/// Unit of a header column such as `speed_mph`, `speed (km/h)`, `time [s]`.
fn column_unit(name: &str) -> Option<String> {
    let name = name.trim();
    if let Some(open) = name.find(['(', '[']) {
        // The closing bracket after the opening one (`)(` has none: no unit).
        let inner = &name[open + 1..];
        let close = inner.rfind([')', ']'])?;
        return Some(inner[..close].trim().to_string());
    }
    let (_, unit) = name.split_once('_')?;
    Some(match unit {
        "kmh" | "km_h" | "kph" => "km/h".to_string(),
        "m_per_s" | "mps" => "m/s".to_string(),
        u => u.to_string(),
    })
}

impl SpeedProfile {
    /// Build from (time s, speed m/s) points; times must strictly increase.
    pub fn from_points(points: Vec<(f64, f64)>) -> Result<SpeedProfile, PointsError> {
        if points.is_empty() {
            return Err(PointsError::Empty);
        }
        for &(t, v) in &points {
            Kind::Time
                .check(t, Sign::Any)
                .map_err(|e| PointsError::Time(t, e))?;
            Kind::Speed
                .check(v, Sign::NonNegative)
                .map_err(|e| PointsError::Speed(v, e))?;
        }
        for w in points.windows(2) {
            if w[1].0 <= w[0].0 {
                return Err(PointsError::NotIncreasing(w[1].0, w[0].0));
            }
        }
        Ok(SpeedProfile { points })
    }

    /// A constant speed.
    pub fn constant(speed: f64) -> SpeedProfile {
        SpeedProfile {
            points: vec![(0.0, speed)],
        }
    }

    /// Parse CSV text; errors carry the 1-based line.
    pub fn parse(text: &str) -> Result<SpeedProfile, (usize, String)> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hline, header) = lines.next().ok_or((0, "empty profile".to_string()))?;
        let cols: Vec<&str> = header.split(',').collect();
        if cols.len() != 2 {
            return Err((
                hline,
                format!(
                    "header `{header}`: expected two columns, time and speed, with units (e.g. `time_s,speed_mph`)"
                ),
            ));
        }
        let unit = |c: &str, kind: Kind, what: &str| -> Result<f64, (usize, String)> {
            let example = match kind {
                Kind::Time => "`time_s` or `time (s)`",
                _ => "`speed_mph` or `speed (km/h)`",
            };
            let u = column_unit(c).ok_or((
                hline,
                format!("column `{c}`: no unit; write e.g. {example} ({what})"),
            ))?;
            unit_scale(u.trim(), kind).map_err(|e| (hline, format!("column `{c}`: {e}")))
        };
        let t_scale = unit(cols[0], Kind::Time, "time")?;
        let v_scale = unit(cols[1], Kind::Speed, "speed")?;
        let mut points: Vec<(f64, f64)> = Vec::new();
        for (n, line) in lines {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 2 {
                return Err((n, format!("`{line}`: expected two values")));
            }
            let num = |s: &str, what: &str| -> Result<f64, (usize, String)> {
                let v: f64 = s
                    .trim()
                    .parse()
                    .map_err(|_| (n, format!("{what} `{}` is not a number", s.trim())))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err((n, format!("{what} `{}` is not finite", s.trim())))
                }
            };
            let t = num(f[0], "time")? * t_scale;
            let v = num(f[1], "speed")? * v_scale;
            if v < 0.0 {
                return Err((n, format!("speed `{}` is negative", f[1].trim())));
            }
            // Same bounds as everywhere else (a speed beyond MAX_SPEED, a time
            // beyond a plausible run, or a value that overflowed on scaling).
            Kind::Time
                .check(t, Sign::Any)
                .map_err(|e| (n, format!("time `{}`: {e}", f[0].trim())))?;
            Kind::Speed
                .check(v, Sign::NonNegative)
                .map_err(|e| (n, format!("speed `{}`: {e}", f[1].trim())))?;
            if let Some(&(tp, _)) = points.last()
                && t <= tp
            {
                return Err((n, format!("time `{}` does not increase", f[0].trim())));
            }
            points.push((t, v));
        }
        if points.is_empty() {
            return Err((hline, "no data rows after the header".into()));
        }
        Ok(SpeedProfile { points })
    }

    /// Speed at time `t`, linearly interpolated, held constant outside the points.
    pub fn speed_at(&self, t: f64) -> f64 {
        let p = &self.points;
        if t <= p[0].0 {
            return p[0].1;
        }
        let last = p[p.len() - 1];
        if t >= last.0 {
            return last.1;
        }
        let k = p.partition_point(|&(tk, _)| tk <= t);
        let (t0, v0) = p[k - 1];
        let (t1, v1) = p[k];
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// Distance travelled from time 0 to `t`, m: the exact integral of the
    /// piecewise-linear speed (held constant before the first and after the last point).
    pub fn distance_to(&self, t: f64) -> f64 {
        let p = &self.points;
        let (t0, v0) = p[0];
        if t <= t0 {
            return v0 * t;
        }
        let mut d = v0 * t0;
        for w in p.windows(2) {
            let ((ta, va), (tb, vb)) = (w[0], w[1]);
            if t <= tb {
                let vt = va + (vb - va) * (t - ta) / (tb - ta);
                return d + 0.5 * (va + vt) * (t - ta);
            }
            d += 0.5 * (va + vb) * (tb - ta);
        }
        let (tl, vl) = p[p.len() - 1];
        d + vl * (t - tl)
    }

    /// Mean speed over `t0..t1`, m/s: distance over time, so a step at this
    /// speed ends exactly where the profile does (no zero-order-hold lag). A
    /// constant profile returns its speed exactly.
    pub fn mean_speed(&self, t0: f64, t1: f64) -> f64 {
        let p = &self.points;
        if p.len() == 1 || t1 <= t0 {
            return self.speed_at(t0);
        }
        // Within one segment the mean is the midpoint speed (cheaper, same value).
        let k0 = p.partition_point(|&(tk, _)| tk <= t0);
        let k1 = p.partition_point(|&(tk, _)| tk < t1);
        if k0 == k1 {
            return self.speed_at(0.5 * (t0 + t1));
        }
        (self.distance_to(t1) - self.distance_to(t0)) / (t1 - t0)
    }

    /// Time of the last point, s.
    pub fn end_time(&self) -> f64 {
        self.points[self.points.len() - 1].0
    }

    /// The points (s, m/s).
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::MPH;

    #[test]
    fn parses_units_and_interpolates() {
        let p = SpeedProfile::parse("# ramp\ntime_s,speed_mph\n0,0\n10,100\n20,100\n").unwrap();
        assert!((p.speed_at(5.0) - 50.0 * MPH).abs() < 1e-12);
        assert!((p.speed_at(25.0) - 100.0 * MPH).abs() < 1e-12);
        let q = SpeedProfile::parse("time (ms), speed (km/h)\n0, 36\n1000, 72\n").unwrap();
        assert!((q.speed_at(0.5) - 15.0).abs() < 1e-12);
    }

    #[test]
    fn a_closing_bracket_before_the_opening_one_is_no_unit_not_a_panic() {
        // Found by the fuzz harness (tests/it/fuzz_inputs.rs), shrunk to this header;
        // slicing `name[open + 1..close]` with close < open panicked.
        assert_eq!(column_unit(")("), None);
        assert_eq!(column_unit("speed )km/h("), None);
        assert_eq!(column_unit("speed (km/h)"), Some("km/h".into()));
        assert!(SpeedProfile::parse(")(,\n").is_err());
    }

    #[test]
    fn bad_profiles_name_the_line() {
        assert_eq!(SpeedProfile::parse("time,speed\n0,1\n").unwrap_err().0, 1);
        assert_eq!(
            SpeedProfile::parse("time_s,speed_mph\n0,1\n0,2\n")
                .unwrap_err()
                .0,
            3
        );
        let e = SpeedProfile::parse("time_s,speed_mph\n0,1\n1,abc\n").unwrap_err();
        assert_eq!(e.0, 3);
        assert!(e.1.contains("abc"));
        assert!(
            SpeedProfile::parse("time_s,speed_mph\n0,-1\n")
                .unwrap_err()
                .1
                .contains("negative")
        );
        assert!(
            SpeedProfile::parse("time_s,speed_furlong\n0,1\n")
                .unwrap_err()
                .1
                .contains("furlong")
        );
    }

    /// Huge speeds and times are refused with the line.
    #[test]
    fn absurd_rows_are_refused() {
        for (text, what) in [
            ("time_s,speed_mph\n0,1e25\n", "speed"),
            ("time_s,speed_mph\n0,1e307\n", "speed"),
            ("time_s,speed (mi/s)\n0,1e306\n", "speed"),
            ("time_s,speed_mph\n-1e308,1\n1e308,2\n", "time"),
        ] {
            let (line, problem) = SpeedProfile::parse(text).unwrap_err();
            assert_eq!(line, 2, "{text}: {problem}");
            assert!(problem.starts_with(what), "{text}: {problem}");
        }
        assert!(SpeedProfile::from_points(vec![(0.0, 1e30)]).is_err());
    }

    /// The header hint proposes a time unit for the time column.
    #[test]
    fn header_hint_matches_the_column() {
        let (_, p) = SpeedProfile::parse("time,speed_mph\n0,1\n").unwrap_err();
        assert!(p.contains("time_s") && !p.contains("km/h"), "{p}");
        let (_, p) = SpeedProfile::parse("time_s,speed\n0,1\n").unwrap_err();
        assert!(p.contains("speed_mph"), "{p}");
    }
}
