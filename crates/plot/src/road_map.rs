//! Road maps: the segments of a road dataset (`geometry.csv`) drawn as lines coloured by a
//! reward, the learned one beside the true one, with routes overlaid.
//!
//! The SVG is written directly rather than through plotters' chart elements: a road map has
//! tens of thousands of segments, and one `<path>` per colour (64 shades of viridis) keeps a
//! 20,000-segment map near half a megabyte per panel where one element per segment would be
//! several times that. Each directed segment is drawn shifted slightly to the right of its
//! direction of travel, so that the two directions of a two-way road show side by side. Colours
//! span the 1st to 99th percentile of each panel's values (the colour bar's ends).

use std::fmt::Write as _;
use std::path::Path;

use fairl_mdp::MdpError;

use crate::palette::{viridis, PALETTE};

/// Shades of the colour scale: segments are binned into this many paths per panel.
const SHADES: usize = 64;
/// Side of a panel's map area, pixels.
const MAP: f64 = 560.0;
/// Margin around a map, pixels.
const MARGIN: f64 = 20.0;
/// Width of a panel's colour bar with its labels, pixels.
const BAR: f64 = 80.0;
/// Height of the title line, pixels.
const TITLE: f64 = 40.0;

/// A route to overlay: the states (segments) of a demonstrated trip and of the route a model
/// predicts for it, in order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RouteDrawing {
    /// The demonstrated trip's states (drawn solid red).
    pub demonstrated: Vec<u32>,
    /// The predicted route's states (drawn dashed black).
    pub predicted: Vec<u32>,
}

/// Draws `path` (an SVG, written atomically): every segment of `geometry` (`[x0, y0, x1, y1]`
/// in metres, one per state) as a line coloured by `learned`, and beside it by `truth` when
/// given, each panel with its own colour bar, and `routes` overlaid on every panel.
///
/// Errors when a reward does not have one value per segment, a route names a state without
/// geometry, or the file cannot be written.
pub fn draw_road_map(
    path: &Path,
    geometry: &[[f64; 4]],
    learned: &[f64],
    truth: Option<&[f64]>,
    routes: &[RouteDrawing],
) -> Result<(), MdpError> {
    let svg = render(geometry, learned, truth, routes).map_err(|m| {
        MdpError::invalid(format!("{}: cannot draw the road map: {m}", path.display()))
    })?;
    fairl_mdp::io::write_atomic(path, svg.as_bytes())
}

/// Maps metres to pixels inside a panel: equal scales on both axes, north up.
struct Frame {
    x0: f64,
    y1: f64,
    scale: f64,
    left: f64,
    top: f64,
}

impl Frame {
    fn new(geometry: &[[f64; 4]], left: f64, top: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for g in geometry {
            for (k, v) in g.iter().enumerate() {
                lo[k % 2] = lo[k % 2].min(*v);
                hi[k % 2] = hi[k % 2].max(*v);
            }
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let scale = if span > 0.0 { MAP / span } else { 1.0 };
        // Centre the smaller dimension.
        let left = left + (MAP - (hi[0] - lo[0]) * scale) / 2.0;
        let top = top + (MAP - (hi[1] - lo[1]) * scale) / 2.0;
        Self {
            x0: lo[0],
            y1: hi[1],
            scale,
            left,
            top,
        }
    }

    /// The segment's ends in pixels, shifted `offset` pixels to the right of its direction.
    fn line(&self, g: &[f64; 4], offset: f64) -> [f64; 4] {
        let px = |x: f64| self.left + (x - self.x0) * self.scale;
        let py = |y: f64| self.top + (self.y1 - y) * self.scale;
        let (a, b, c, d) = (px(g[0]), py(g[1]), px(g[2]), py(g[3]));
        let len = (c - a).hypot(d - b);
        // Right of the direction of travel, in screen coordinates (y down): (-dy, dx).
        let (ox, oy) = if len > 0.0 {
            (-(d - b) / len * offset, (c - a) / len * offset)
        } else {
            (0.0, 0.0)
        };
        [a + ox, b + oy, c + ox, d + oy]
    }
}

/// The colour scale of `values`: from the 1st to the 99th percentile of the finite values, so
/// that a few extreme segments (a long service road) do not wash out the rest of the map;
/// values beyond take the end colours. A constant is widened to a unit span.
fn colour_range(values: &[f64]) -> (f64, f64) {
    let mut finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return (0.0, 1.0);
    }
    finite.sort_unstable_by(f64::total_cmp);
    let k = finite.len() / 100;
    let (lo, hi) = (finite[k], finite[finite.len() - 1 - k]);
    if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    }
}

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// `M x y L x y` of one line, to a tenth of a pixel.
fn move_line(d: &mut String, [a, b, c, e]: [f64; 4]) {
    write!(d, "M{a:.1} {b:.1}L{c:.1} {e:.1}").expect("writing to a String");
}

fn render(
    geometry: &[[f64; 4]],
    learned: &[f64],
    truth: Option<&[f64]>,
    routes: &[RouteDrawing],
) -> Result<String, String> {
    let n = geometry.len();
    if n == 0 {
        return Err("no segments to draw".into());
    }
    let mut panels = vec![("learned reward", learned)];
    if let Some(t) = truth {
        panels.push(("true reward", t));
    }
    for (name, values) in &panels {
        if values.len() != n {
            return Err(format!("{} {name} values for {n} segments", values.len()));
        }
    }
    for (i, r) in routes.iter().enumerate() {
        if let Some(s) = r
            .demonstrated
            .iter()
            .chain(&r.predicted)
            .find(|&&s| s as usize >= n)
        {
            return Err(format!(
                "route {i} passes state {s}, beyond the {n} segments"
            ));
        }
    }
    let panel_width = MAP + 2.0 * MARGIN + BAR;
    let (width, height) = (
        panel_width * panels.len() as f64,
        TITLE + MAP + 2.0 * MARGIN,
    );
    let mut svg = String::with_capacity(n * 30 * panels.len() + 4096);
    writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}">"#
    )
    .expect("writing to a String");
    writeln!(
        svg,
        r#"<rect width="{width}" height="{height}" fill="white"/>"#
    )
    .unwrap();
    let thin = if n > 5000 { 1.0 } else { 2.0 };
    let offset = thin * 0.75;
    for (p, (name, values)) in panels.iter().enumerate() {
        let left = p as f64 * panel_width;
        let frame = Frame::new(geometry, left + MARGIN, TITLE + MARGIN);
        writeln!(
            svg,
            r#"<text x="{}" y="26" font-family="sans-serif" font-size="18" text-anchor="middle">{name}</text>"#,
            left + MARGIN + MAP / 2.0
        )
        .unwrap();
        let (lo, hi) = colour_range(values);
        let mut paths = vec![String::new(); SHADES];
        for (g, &v) in geometry.iter().zip(values.iter()) {
            let t = if v.is_finite() {
                (v - lo) / (hi - lo)
            } else {
                0.0
            };
            let shade = ((t * SHADES as f64) as usize).min(SHADES - 1);
            move_line(&mut paths[shade], frame.line(g, offset));
        }
        for (shade, d) in paths.iter().enumerate().filter(|(_, d)| !d.is_empty()) {
            let colour = hex(viridis((shade as f64 + 0.5) / SHADES as f64));
            writeln!(
                svg,
                r#"<path d="{d}" stroke="{colour}" stroke-width="{thin}" stroke-linecap="round" fill="none"/>"#
            )
            .unwrap();
        }
        for r in routes {
            for (states, colour, dash) in [
                (&r.demonstrated, hex(PALETTE[3]), ""),
                (
                    &r.predicted,
                    "#000000".to_string(),
                    r#" stroke-dasharray="6 4""#,
                ),
            ] {
                if states.is_empty() {
                    continue;
                }
                let mut d = String::new();
                for &s in states.iter() {
                    move_line(&mut d, frame.line(&geometry[s as usize], offset));
                }
                writeln!(
                    svg,
                    r#"<path d="{d}" stroke="{colour}" stroke-width="{}" stroke-linecap="round" fill="none"{dash}/>"#,
                    thin + 2.0
                )
                .unwrap();
            }
        }
        colour_bar(&mut svg, left + MARGIN + MAP + MARGIN, (lo, hi));
    }
    if !routes.is_empty() {
        writeln!(
            svg,
            r#"<text x="{}" y="{}" font-family="sans-serif" font-size="13" fill="{}">demonstrated: solid red; predicted: dashed black</text>"#,
            MARGIN,
            height - 6.0,
            hex(PALETTE[7])
        )
        .unwrap();
    }
    svg.push_str("</svg>\n");
    Ok(svg)
}

/// A vertical colour bar at `x`, labelled with its ends and middle.
fn colour_bar(svg: &mut String, x: f64, (lo, hi): (f64, f64)) {
    const STEPS: usize = 32;
    let (top, h) = (TITLE + MARGIN, MAP);
    let step = h / STEPS as f64;
    for i in 0..STEPS {
        // The top of the bar is the largest value.
        let y = top + h - (i + 1) as f64 * step;
        let colour = hex(viridis((i as f64 + 0.5) / STEPS as f64));
        writeln!(
            svg,
            r#"<rect x="{x}" y="{y:.1}" width="16" height="{:.1}" fill="{colour}"/>"#,
            step + 0.5
        )
        .unwrap();
    }
    for (value, y) in [(hi, top), ((lo + hi) / 2.0, top + h / 2.0), (lo, top + h)] {
        writeln!(
            svg,
            r#"<text x="{}" y="{:.1}" font-family="sans-serif" font-size="13">{}</text>"#,
            x + 20.0,
            y + 4.0,
            crate::lines::tick(value)
        )
        .unwrap();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks that every tag is closed in order (enough XML for our own output).
    fn well_formed(svg: &str) -> bool {
        let mut stack: Vec<&str> = Vec::new();
        let mut rest = svg;
        while let Some(start) = rest.find('<') {
            let Some(end) = rest[start..].find('>') else {
                return false;
            };
            let tag = &rest[start + 1..start + end];
            rest = &rest[start + end + 1..];
            if let Some(name) = tag.strip_prefix('/') {
                if stack.pop() != Some(name.trim()) {
                    return false;
                }
            } else if !tag.ends_with('/') && !tag.starts_with('?') {
                stack.push(tag.split_whitespace().next().unwrap_or(""));
            }
        }
        stack.is_empty() && rest.trim().is_empty()
    }

    #[test]
    fn writes_a_well_formed_svg_with_both_panels_and_the_routes() {
        // A 30 x 30 street grid's horizontal links, both directions.
        let mut geometry = Vec::new();
        for j in 0..30 {
            for i in 0..29 {
                let (x, y) = (i as f64 * 100.0, j as f64 * 100.0);
                geometry.push([x, y, x + 100.0, y]);
                geometry.push([x + 100.0, y, x, y]);
            }
        }
        let n = geometry.len();
        let learned: Vec<f64> = (0..n).map(|s| -(s as f64 % 7.0) - 1.0).collect();
        let truth: Vec<f64> = (0..n).map(|s| -(s as f64 % 3.0) - 1.0).collect();
        let routes = [RouteDrawing {
            demonstrated: vec![0, 2, 4],
            predicted: vec![0, 2, 60],
        }];
        let tmp = std::env::temp_dir().join(format!("fairl-road-map-{}", std::process::id()));
        std::fs::create_dir_all(&tmp).unwrap();
        let path = tmp.join("map.svg");
        draw_road_map(&path, &geometry, &learned, Some(&truth), &routes).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_dir_all(&tmp).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(well_formed(&svg));
        assert!(svg.contains("learned reward") && svg.contains("true reward"));
        assert!(svg.contains("stroke-dasharray"));
        // One path per shade in use and panel, plus the routes: far fewer than segments.
        assert!(svg.matches("<path").count() < 2 * SHADES + 4 + 1);
        assert!(svg.len() < n * 2 * 40, "{} bytes", svg.len());
        let err = render(&geometry, &learned[1..], None, &[]).unwrap_err();
        assert!(err.contains("values for"), "{err}");
        let bad = [RouteDrawing {
            demonstrated: vec![n as u32],
            predicted: vec![],
        }];
        assert!(render(&geometry, &learned, None, &bad).is_err());
        assert!(well_formed(
            &render(&geometry, &learned, None, &[]).unwrap()
        ));
    }

    #[test]
    fn colour_ranges_skip_outliers_and_widen_constants() {
        let mut values: Vec<f64> = (0..200).map(f64::from).collect();
        values[0] = -1e6;
        values.push(f64::NAN);
        assert_eq!(colour_range(&values), (2.0, 197.0));
        assert_eq!(colour_range(&[2.0, 2.0]), (1.5, 2.5));
        assert_eq!(colour_range(&[f64::NAN]), (0.0, 1.0));
    }
}
