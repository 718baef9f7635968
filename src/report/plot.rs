//! Minimal SVG line charts (no font or image dependencies): series, log or linear y,
//! shaded x bands for predicted resonances.

use std::fmt::Write as _;

/// One line on a chart.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
}

/// A shaded vertical band, e.g. a predicted resonant speed range.
pub struct ShadedBand {
    /// Legend text.
    pub name: String,
    /// x range.
    pub from: f64,
    /// x range.
    pub to: f64,
}

/// A chart description.
pub struct Chart {
    /// Title line.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Lines.
    pub series: Vec<Series>,
    /// Shaded x bands.
    pub bands: Vec<ShadedBand>,
}

/// How a chart is drawn beyond its data ([`Chart::to_svg`] uses the defaults).
#[derive(Clone, Debug, Default)]
pub struct Style {
    /// Series (by index) drawn dashed, such as limit lines.
    pub dashed: Vec<usize>,
    /// Legend text for the shaded bands (default: the first band's name).
    pub band_legend: Option<String>,
    /// Print each band's name at its top edge.
    pub band_labels: bool,
}

const COLORS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
];
const W: f64 = 900.0;
const H: f64 = 520.0;
const L: f64 = 80.0;
const R: f64 = 20.0;
const T: f64 = 50.0;
const B: f64 = 60.0;

/// Ticks at multiples of a 1-2-5 step within `lo..=hi`, with labels printed to the
/// step's decimals (`0.6`, not `0.6000000000000001`).
fn nice_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let span = (hi - lo).max(1e-300);
    let raw = span / 6.0;
    let exp = raw.log10().floor();
    let mag = 10f64.powf(exp);
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 7.0)
        .unwrap_or(10.0 * mag);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    // Multiples of the step, not a running sum, so no rounding accumulates.
    (first..=last.min(first + 100))
        .map(|k| {
            let t = k as f64 * step;
            let label = format!("{:.*}", decimals, t);
            let label = if label
                .trim_start_matches('-')
                .trim_matches(['0', '.'])
                .is_empty()
            {
                "0".to_string()
            } else {
                label
            };
            (t, label)
        })
        .collect()
}

/// A power of ten as a label: `0.01`, `1`, `100`, or `1e-5` beyond that.
fn decade_label(e: i32) -> String {
    match e {
        -3..=-1 => format!("{:.*}", (-e) as usize, 10f64.powi(e)),
        0..=4 => format!("{}", 10i64.pow(e as u32)),
        _ => format!("1e{e}"),
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Chart {
    /// Render to an SVG document.
    pub fn to_svg(&self) -> String {
        self.to_svg_styled(&Style::default())
    }

    /// Render to an SVG document with `style`. A non-finite point breaks a line (one
    /// series, one colour and legend row, several pieces: ± limits).
    pub fn to_svg_styled(&self, style: &Style) -> String {
        let pts = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let ty = |y: f64| if self.log_y { y.max(1e-300).log10() } else { y };
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in pts {
            if self.log_y && y <= 0.0 {
                continue;
            }
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(ty(y));
            y1 = y1.max(ty(y));
        }
        // The axis spans the data; a band beyond it is clipped, not stretched to.
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if self.log_y {
            y0 = y0.floor();
            y1 = y1.ceil().max(y0 + 1.0);
        } else {
            // A flat series (constant speed, zero timing in lock-step): give it a visible range,
            // else the tick step vanishes below the values' resolution.
            if y1 - y0 < 1e-9 * y0.abs().max(y1.abs()).max(1.0) {
                let d = 0.05 * y0.abs().max(1.0);
                (y0, y1) = (y0 - d, y1 + d);
            }
            let pad = 0.05 * (y1 - y0).max(1e-12);
            // Clamp to zero only above it: a line at exactly 0 (a `> 0 N` limit, a
            // 0/1 flag) would lie on the frame and vanish.
            y0 = if y0 > 0.0 && y0 - pad < 0.0 {
                0.0
            } else {
                y0 - pad
            };
            y1 += pad;
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        let px = |x: f64| L + (x - x0) / (x1 - x0) * (W - L - R);
        // The legend sits above the plot area, one row per entry, so it never covers data.
        let legend_rows = self.series.iter().filter(|s| !s.points.is_empty()).count()
            + usize::from(!self.bands.is_empty());
        let top = T + 16.0 * legend_rows as f64;
        let py = |y: f64| H - B - (y - y0) / (y1 - y0) * (H - top - B);
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            s,
            r#"<text x="{}" y="24" text-anchor="middle" font-size="15">{}</text>"#,
            W / 2.0,
            esc(&self.title)
        );
        for b in &self.bands {
            let (from, to) = (b.from.max(x0), b.to.min(x1));
            if from > to {
                continue;
            }
            let b = ShadedBand {
                name: b.name.clone(),
                from,
                to,
            };
            let _ = writeln!(
                s,
                r##"<rect x="{:.1}" y="{top}" width="{:.1}" height="{:.1}" fill="#ffd54f" fill-opacity="0.45"><title>{}</title></rect>"##,
                px(b.from),
                (px(b.to) - px(b.from)).max(1.5),
                H - top - B,
                esc(&b.name)
            );
            if style.band_labels {
                let _ = writeln!(
                    s,
                    r##"<text x="{:.1}" y="{:.1}" font-size="10" fill="#6d4c00">{}</text>"##,
                    px(b.from) + 2.0,
                    top + 11.0,
                    esc(&b.name)
                );
            }
        }
        for (t, label) in nice_ticks(x0, x1) {
            let x = px(t);
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{}" stroke="#ddd"/><text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"##,
                H - B,
                H - B + 16.0,
                label
            );
        }
        // Only ticks inside the plot area (a tick below it was drawn clipped).
        let yt: Vec<(f64, String)> = if self.log_y {
            (y0.ceil() as i32..=y1.floor() as i32)
                .map(|e| (e as f64, decade_label(e)))
                .collect()
        } else {
            nice_ticks(y0, y1)
        };
        for (t, label) in yt {
            let y = py(t);
            let _ = writeln!(
                s,
                r##"<line x1="{L}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{label}</text>"##,
                W - R,
                L - 6.0,
                y + 4.0
            );
        }
        let _ = writeln!(
            s,
            r#"<rect x="{L}" y="{top}" width="{}" height="{}" fill="none" stroke="black"/>"#,
            W - L - R,
            H - top - B
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            (L + W - R) / 2.0,
            H - 18.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate(18,{}) rotate(-90)" text-anchor="middle">{}</text>"#,
            (top + H - B) / 2.0,
            esc(&self.y_label)
        );
        // A series' colour is its place in the list, so a case keeps its colour in every
        // panel even where an earlier series has no points (and no legend row).
        let mut rows = 0;
        for (k, ser) in self.series.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            if ser.points.is_empty() {
                continue;
            }
            let visible: Vec<(f64, f64)> = ser
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite() && (!self.log_y || p.1 > 0.0))
                .collect();
            if ser.markers {
                // Dense series get small dots, so a line under them stays visible.
                let r = if visible.len() > 100 { 1.6 } else { 3.5 };
                for (x, y) in &visible {
                    let _ = writeln!(
                        s,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="{r}" fill="{c}"/>"#,
                        px(*x),
                        py(ty(*y))
                    );
                }
            } else {
                let dash = if style.dashed.contains(&k) {
                    r#" stroke-dasharray="6 4""#
                } else {
                    ""
                };
                let drawable = |p: &(f64, f64)| {
                    p.0.is_finite() && p.1.is_finite() && (!self.log_y || p.1 > 0.0)
                };
                for piece in ser.points.split(|p| !drawable(p)).filter(|p| !p.is_empty()) {
                    let d: Vec<String> = piece
                        .iter()
                        .map(|(x, y)| format!("{:.1},{:.1}", px(*x), py(ty(*y))))
                        .collect();
                    let _ = writeln!(
                        s,
                        r#"<polyline fill="none" stroke="{c}" stroke-width="1.4"{dash} points="{}"/>"#,
                        d.join(" ")
                    );
                }
            }
            let ly = T - 4.0 + 16.0 * rows as f64;
            rows += 1;
            // The swatch is drawn as the series is: a dot for markers, a bar for a line.
            let swatch = if ser.markers {
                format!(
                    r#"<circle cx="{}" cy="{}" r="3.5" fill="{c}"/>"#,
                    L + 7.0,
                    ly - 4.0
                )
            } else {
                format!(
                    r#"<rect x="{}" y="{}" width="14" height="4" fill="{c}"/>"#,
                    L,
                    ly - 6.0
                )
            };
            let _ = writeln!(
                s,
                r#"{swatch}<text x="{}" y="{}">{}</text>"#,
                L + 20.0,
                ly,
                esc(&ser.name)
            );
        }
        if let Some(b) = self.bands.first() {
            let name = style.band_legend.as_ref().unwrap_or(&b.name);
            let ly = T - 4.0 + 16.0 * rows as f64;
            let _ = writeln!(
                s,
                r##"<rect x="{}" y="{}" width="14" height="10" fill="#ffd54f"/><text x="{}" y="{}">{}</text>"##,
                L,
                ly - 9.0,
                L + 20.0,
                ly,
                esc(name)
            );
        }
        s.push_str("</svg>\n");
        s
    }
}

/// Several charts side by side in one SVG, `columns` per row, under one title.
pub fn panels(title: &str, charts: &[Chart], columns: usize) -> String {
    let columns = columns.clamp(1, charts.len().max(1));
    let rows = charts.len().div_ceil(columns);
    let head = 36.0;
    let (w, h) = (W * columns as f64, head + H * rows as f64);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    // A long title shrinks to fit the width (bold sans: about 0.6 em per character).
    let size = (w / (0.62 * title.chars().count().max(1) as f64)).clamp(9.0, 17.0);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="24" text-anchor="middle" font-size="{size:.1}" font-weight="bold">{}</text>"#,
        w / 2.0,
        esc(title)
    );
    for (k, c) in charts.iter().enumerate() {
        let (x, y) = (W * (k % columns) as f64, head + H * (k / columns) as f64);
        // Each chart is a nested <svg> placed at its cell.
        let inner = c
            .to_svg()
            .replacen("<svg ", &format!(r#"<svg x="{x}" y="{y}" "#), 1);
        s.push_str(&inner);
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_series_keeps_its_colour_when_an_earlier_one_is_empty_and_dots_get_a_dot_swatch() {
        let s = |name: &str, points: Vec<(f64, f64)>, markers| Series {
            name: name.into(),
            points,
            markers,
        };
        let svg = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: false,
            series: vec![
                s("dots", vec![(0.0, 1.0), (1.0, 2.0)], true),
                s("empty", vec![], false),
                s("third", vec![(0.0, 2.0), (1.0, 3.0)], false),
            ],
            bands: vec![],
        }
        .to_svg();
        assert!(
            !svg.contains(">empty<"),
            "no legend row for an empty series"
        );
        assert!(svg.contains(&format!(r#"<polyline fill="none" stroke="{}""#, COLORS[2])));
        assert!(svg.contains(&format!(
            r#"<rect x="{L}" y="{}" width="14" height="4" fill="{}"/><text"#,
            T - 4.0 + 16.0 - 6.0,
            COLORS[2]
        )));
        assert!(
            svg.contains(&format!(r#"r="3.5" fill="{}"/><text"#, COLORS[0])),
            "{svg}"
        );
    }

    #[test]
    fn a_flat_series_plots_with_a_few_ticks() {
        let c = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: false,
            series: vec![Series {
                name: "flat".into(),
                points: vec![(0.0, 134.112), (1.0, 134.112)],
                markers: false,
            }],
            bands: vec![],
        };
        let svg = c.to_svg();
        assert!(svg.matches("<line").count() < 40, "{}", svg.len());
    }

    /// A ± limit is one series in two pieces (one colour, one legend row), dashed; a line
    /// at exactly 0 lies above the frame's bottom edge, not on it.
    #[test]
    fn a_nan_breaks_a_line_and_a_zero_line_stays_off_the_frame() {
        let c = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: false,
            series: vec![
                Series {
                    name: "data".into(),
                    points: vec![(0.0, 1.0), (1.0, 5.0)],
                    markers: false,
                },
                Series {
                    name: "limit (±)".into(),
                    points: vec![
                        (0.0, 0.0),
                        (1.0, 0.0),
                        (f64::NAN, f64::NAN),
                        (0.0, 6.0),
                        (1.0, 6.0),
                    ],
                    markers: false,
                },
            ],
            bands: vec![],
        };
        let style = Style {
            dashed: vec![1],
            ..Style::default()
        };
        let svg = c.to_svg_styled(&style);
        assert_eq!(svg.matches("<polyline").count(), 3, "{svg}");
        assert_eq!(
            svg.matches(&format!(
                "stroke=\"{}\" stroke-width=\"1.4\" stroke-dasharray",
                COLORS[1]
            ))
            .count(),
            2
        );
        assert_eq!(svg.matches(">limit (±)</text>").count(), 1);
        let bottom = H - B;
        let zero_y: f64 = svg
            .lines()
            .find(|l| l.contains("stroke-dasharray"))
            .and_then(|l| l.split("points=\"").nth(1))
            .and_then(|p| p.split([',', ' ']).nth(1))
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            zero_y < bottom - 2.0,
            "the zero line at y {zero_y} lies on the frame at {bottom}"
        );
    }

    #[test]
    fn ticks_cover_range() {
        let t = nice_ticks(0.0, 300.0);
        assert_eq!(t.first().map(|t| t.0), Some(0.0));
        assert_eq!(t.last().map(|t| t.0), Some(300.0));
    }

    /// Issue 7: labels printed `0.6000000000000001`.
    #[test]
    fn tick_labels_are_clean() {
        let labels: Vec<String> = nice_ticks(0.0, 1.3).into_iter().map(|t| t.1).collect();
        assert_eq!(labels, ["0", "0.2", "0.4", "0.6", "0.8", "1.0", "1.2"]);
        let labels: Vec<String> = nice_ticks(-0.03, 0.03).into_iter().map(|t| t.1).collect();
        assert!(labels.iter().all(|l| l.len() <= 5), "{labels:?}");
        assert_eq!(decade_label(-2), "0.01");
        assert_eq!(decade_label(2), "100");
    }

    /// Issue 7: `--to 60 mph` stretched the axis to a band at 107 mph.
    #[test]
    fn bands_beyond_the_data_do_not_stretch_the_axis() {
        let c = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: false,
            series: vec![Series {
                name: "a".into(),
                points: vec![(5.0, 1.0), (60.0, 2.0)],
                markers: false,
            }],
            bands: vec![ShadedBand {
                name: "far".into(),
                from: 103.0,
                to: 107.0,
            }],
        };
        let svg = c.to_svg();
        assert!(!svg.contains(">100<") && !svg.contains(">107"), "{svg}");
        assert!(
            !svg.contains("<title>far</title>"),
            "a band outside is not drawn"
        );
    }

    #[test]
    fn panels_place_every_chart_in_its_cell() {
        let chart = |name: &str| Chart {
            title: name.into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: false,
            series: vec![Series {
                name: "s".into(),
                points: vec![(0.0, 1.0), (1.0, 2.0)],
                markers: false,
            }],
            bands: vec![],
        };
        let svg = panels("all", &[chart("a"), chart("b"), chart("c")], 2);
        assert_eq!(svg.matches("<polyline").count(), 3);
        assert!(svg.contains(r#"<svg x="900" y="36""#) && svg.contains(r#"<svg x="0" y="556""#));
        assert!(
            svg.contains(r#"width="1800" height="1076""#),
            "{}",
            &svg[..200]
        );
    }

    #[test]
    fn svg_has_a_polyline_per_series() {
        let c = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: true,
            series: vec![
                Series {
                    name: "a".into(),
                    points: vec![(1.0, 1.0), (2.0, 10.0)],
                    markers: false,
                },
                Series {
                    name: "b".into(),
                    points: vec![(1.0, 0.1), (2.0, 0.0)],
                    markers: false,
                },
            ],
            bands: vec![ShadedBand {
                name: "band".into(),
                from: 1.2,
                to: 1.4,
            }],
        };
        let svg = c.to_svg();
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains("fill=\"#ffd54f\""));
    }
}
