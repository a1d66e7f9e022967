//! The figures, drawn with plotters into SVG and PNG: line charts of a metric against
//! the swept value with 95 % error bars, and the trajectory / time-splitting figure
//! (top view, 3D view, δ per slot).
//!
//! Text needs a font: plotters' `ab_glyph` text backend has none built in, and CI
//! machines may have no system fonts, so DejaVu Sans (deploy/fonts, Bitstream Vera
//! licence) is embedded in the binary and registered once as `sans-serif`.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

use skyisles_model::{Report, Scenario, Solution};

use skyisles_output::write_atomic;

static FONT: &[u8] = include_bytes!("../../../deploy/fonts/DejaVuSans.ttf");

/// Registers the embedded font under the family name plotters asks for.
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("the embedded DejaVu Sans font does not parse");
        }
    });
}

/// The files a figure was written to.
#[derive(Debug, Clone)]
pub struct Written {
    /// The SVG.
    pub svg: PathBuf,
    /// The PNG.
    pub png: PathBuf,
}

/// A figure that can draw itself on any backend.
trait Figure {
    /// Draws on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

/// Draws `figure` twice, into `<stem>.svg` and `<stem>.png`, each written atomically.
fn both(stem: &Path, size: (u32, u32), figure: &impl Figure) -> anyhow::Result<Written> {
    register_font();
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        figure.draw(&root)?;
        root.present().map_err(|e| anyhow::anyhow!("svg: {e:?}"))?;
    }
    write_atomic(&svg, text.as_bytes())?;
    // Drawn in memory and encoded here, so the PNG goes through the one atomic write
    // like every other file (a backend that opened the path itself would follow links).
    let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        figure.draw(&root)?;
        root.present().map_err(|e| anyhow::anyhow!("png: {e:?}"))?;
    }
    let image = image::RgbImage::from_raw(size.0, size.1, pixels).ok_or_else(|| anyhow::anyhow!("png: buffer size"))?;
    let mut encoded = std::io::Cursor::new(Vec::new());
    image.write_to(&mut encoded, image::ImageFormat::Png).map_err(|e| anyhow::anyhow!("png: {e}"))?;
    write_atomic(&png, encoded.get_ref())?;
    Ok(Written { svg, png })
}

/// Turns a plotters error into ours.
fn pe<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing failed: {e:?}")
}

/// One line of a chart: (x, mean, low, high) per point, low/high the error bar
/// (NaN: none).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Index into the palette.
    pub style: usize,
    /// The points.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// The colour of a series' style.
pub fn palette(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(40, 40, 40),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
        RGBColor(23, 190, 207),
    ];
    COLORS[i % COLORS.len()]
}

/// A line chart of `series` with error bars, legend and labelled axes.
pub fn line_chart(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
) -> anyhow::Result<Written> {
    let finite = |v: f64| v.is_finite();
    let xs: Vec<f64> = series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).filter(|v| finite(*v)).collect();
    let ys: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter().flat_map(|p| [p.1, p.2, p.3]))
        .filter(|v| finite(*v) && (!log_y || *v > 0.0))
        .collect();
    let (x0, x1) = span(&xs, 0.06);
    let (mut y0, mut y1) = span(&ys, 0.08);
    if log_y {
        let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (y0, y1) = if lo.is_finite() { (lo / 1.5, hi * 1.5) } else { (1e-3, 1.0) };
    }
    let dodge = (x1 - x0) * 0.008;
    let k = series.len() as f64;
    let chart = LineChart { title, x_label, y_label, series, x: (x0, x1), y: (y0, y1), log_y, dodge, k };
    both(stem, (900, 600), &chart)
}

struct LineChart<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    series: &'a [Series],
    x: (f64, f64),
    y: (f64, f64),
    log_y: bool,
    dodge: f64,
    k: f64,
}

impl Figure for LineChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_lines(
            root,
            self.title,
            self.x_label,
            self.y_label,
            self.series,
            self.x,
            self.y,
            self.log_y,
            self.dodge,
            self.k,
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    log_y: bool,
    dodge: f64,
    k: f64,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(pe)?;
    let mut builder = ChartBuilder::on(root);
    builder.caption(title, ("sans-serif", 24)).margin(16).x_label_area_size(50).y_label_area_size(80);
    // A band above the data as tall as the legend, which sits in it: it covers no point.
    let plot_px = (f64::from(root.dim_in_pixel().1) - 24.0 - 2.0 * 16.0 - 50.0 - 12.0).max(100.0);
    let band = ((series.len() as f64 * 21.0 + 24.0) / plot_px).min(0.6);
    let grow = |lo: f64, hi: f64| hi + (hi - lo) * band / (1.0 - band);
    let y1 = if log_y { 10f64.powf(grow(y0.log10(), y1.log10())) } else { grow(y0, y1) };
    macro_rules! body {
        ($chart:ident) => {{
            $chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(pe)?;
            for (i, s) in series.iter().enumerate() {
                let color = palette(s.style);
                let off = (i as f64 - (k - 1.0) / 2.0) * dodge;
                let pts: Vec<(f64, f64)> =
                    s.points.iter().filter(|p| p.1.is_finite()).map(|p| (p.0 + off, p.1)).collect();
                $chart
                    .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                    .map_err(pe)?
                    .label(s.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2)));
                // Each series its own shape (circle, triangle, square, diamond), the
                // earlier ones larger: a line drawn over another leaves the other's
                // markers showing around its own. At most about 30 markers a series (a
                // history of thousands of rows would be a band of them), the last always.
                let (r, fill) = (4 + (series.len() - 1 - i).min(3) as i32, color.filled());
                let every = pts.len().div_ceil(30).max(1);
                let pts: Vec<(f64, f64)> = pts
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| j % every == 0 || j + 1 == pts.len())
                    .map(|(_, &p)| p)
                    .collect();
                match i % 4 {
                    0 => $chart.draw_series(pts.iter().map(|&p| Circle::new(p, r, fill))),
                    1 => $chart.draw_series(pts.iter().map(|&p| TriangleMarker::new(p, r + 1, fill))),
                    2 => $chart.draw_series(
                        pts.iter()
                            .map(|&p| EmptyElement::at(p) + Rectangle::new([(1 - r, 1 - r), (r - 1, r - 1)], fill)),
                    ),
                    _ => $chart.draw_series(pts.iter().map(|&p| {
                        EmptyElement::at(p) + Polygon::new(vec![(0, -r - 1), (r + 1, 0), (0, r + 1), (-r - 1, 0)], fill)
                    })),
                }
                .map_err(pe)?;
                let cap = dodge * 0.8;
                for p in s.points.iter().filter(|p| p.1.is_finite() && p.2.is_finite() && p.3.is_finite()) {
                    let x = p.0 + off;
                    let (lo, hi) = if log_y { (p.2.max(y0), p.3) } else { (p.2, p.3) };
                    $chart
                        .draw_series([
                            PathElement::new(vec![(x, lo), (x, hi)], color.stroke_width(1)),
                            PathElement::new(vec![(x - cap, lo), (x + cap, lo)], color.stroke_width(1)),
                            PathElement::new(vec![(x - cap, hi), (x + cap, hi)], color.stroke_width(1)),
                        ])
                        .map_err(pe)?;
                }
            }
            $chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .label_font(("sans-serif", 15))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(pe)?;
        }};
    }
    if log_y {
        let ticks = log_ticks(y0, y1);
        let mut chart = builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale().with_key_points(ticks)).map_err(pe)?;
        body!(chart);
    } else {
        let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(pe)?;
        body!(chart);
    }
    Ok(())
}

/// The 1, 2, 5 of every decade within [lo, hi] (the powers of ten alone beyond four
/// decades; the two ends when no such point falls inside): a log axis labelled more
/// densely than at its powers of ten, and never with fewer than two labels.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut ticks = Vec::new();
    if lo > 0.0 && hi > lo && (hi / lo).is_finite() {
        let steps: &[f64] = if hi / lo > 1e4 { &[1.0] } else { &[1.0, 2.0, 5.0] };
        let mut decade = 10f64.powf(lo.log10().floor());
        while decade <= hi && ticks.len() < 64 {
            ticks.extend(steps.iter().map(|m| m * decade).filter(|&v| v >= lo && v <= hi));
            decade *= 10.0;
        }
    }
    if ticks.len() < 2 {
        ticks = vec![lo, hi];
    }
    ticks
}

/// An axis tick label: at most three decimals, trailing zeros dropped (a log axis
/// otherwise prints 0.30000000000000004).
fn tick(v: f64) -> String {
    if v != 0.0 && v.abs() < 0.01 {
        return format!("{v:.1e}");
    }
    let text = if v.abs() >= 100.0 { format!("{v:.0}") } else { format!("{v:.3}") };
    if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.').to_string() } else { text }
}

/// [min, max] of `v` widened by `pad` of its span (a unit span around a single value).
fn span(v: &[f64], pad: f64) -> (f64, f64) {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let w = hi - lo;
    if w <= 0.0 {
        let a = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - a, hi + a);
    }
    (lo - pad * w, hi + pad * w)
}

/// The colour of a time-splitting ratio: blue (δ = 0, harvest) to red (δ = 1, transmit).
pub fn delta_color(delta: f64) -> RGBColor {
    let t = delta.clamp(0.0, 1.0);
    let mix = |a: u8, b: u8| (a as f64 + t * (b as f64 - a as f64)).round() as u8;
    RGBColor(mix(31, 214), mix(119, 39), mix(180, 40))
}

/// The trajectory and time-splitting figure of one solution: the top view and a 3D
/// view of the path, each waypoint coloured by the δ of the slot it starts, GBS and
/// user marked; below, δ per slot as Gantt-like bars (transmit δ_i, harvest 1 − δ_i)
/// with the distances to the GBS and the user on a second axis.
pub fn trajectory_figure(
    stem: &Path,
    title: &str,
    scenario: &Scenario,
    solution: &Solution,
    report: &Report,
) -> anyhow::Result<Written> {
    both(stem, (1200, 950), &TrajectoryChart { title, scenario, solution, report })
}

struct TrajectoryChart<'a> {
    title: &'a str,
    scenario: &'a Scenario,
    solution: &'a Solution,
    report: &'a Report,
}

impl Figure for TrajectoryChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_trajectory(root, self.title, self.scenario, self.solution, self.report)
    }
}

fn draw_trajectory<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    scenario: &Scenario,
    solution: &Solution,
    report: &Report,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(pe)?;
    let root = root.titled(title, ("sans-serif", 24)).map_err(pe)?;
    let (top, bottom) = root.split_vertically(560);
    let (left, right) = top.split_horizontally(600);
    let g = &scenario.geometry;
    let h = g.altitude_m;
    let wp = &solution.waypoints;
    let n = solution.delta.len();
    let color_of = |j: usize| if j < n { delta_color(solution.delta[j]) } else { RGBColor(120, 120, 120) };

    // Top view.
    let mut xs: Vec<f64> = wp.iter().map(|p| p[0]).collect();
    let mut ys: Vec<f64> = wp.iter().map(|p| p[1]).collect();
    xs.extend([g.gbs[0], g.user[0], g.area_x[0], g.area_x[1]]);
    ys.extend([g.gbs[1], g.user[1], g.area_y[0], g.area_y[1]]);
    for z in &g.keep_out {
        xs.extend([z.center[0] - z.radius_m, z.center[0] + z.radius_m]);
        ys.extend([z.center[1] - z.radius_m, z.center[1] + z.radius_m]);
    }
    let (x0, x1) = span(&xs, 0.06);
    let (y0, y1) = span(&ys, 0.1);
    // Equal scales on both axes (a zone is a circle, a turn is the angle it is): the
    // plotting area's size in pixels, less the margins, label areas and caption below.
    let (w_px, h_px) = left.dim_in_pixel();
    let (w_px, h_px) =
        (f64::from(w_px.saturating_sub(2 * 12 + 50).max(1)), f64::from(h_px.saturating_sub(2 * 12 + 40 + 25).max(1)));
    let per_px = ((x1 - x0) / w_px).max((y1 - y0) / h_px);
    let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (x0, x1) = (xm - 0.5 * per_px * w_px, xm + 0.5 * per_px * w_px);
    let (y0, y1) = (ym - 0.5 * per_px * h_px, ym + 0.5 * per_px * h_px);
    let mut chart = ChartBuilder::on(&left)
        .caption("Top view (colour: δ, blue 0 = harvest … red 1 = transmit)", ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(pe)?;
    // Keep-out zones, under the path: the disc and its edge.
    let disc = |z: &skyisles_model::KeepOut| -> Vec<(f64, f64)> {
        (0..=96)
            .map(|v| {
                let a = std::f64::consts::TAU * v as f64 / 96.0;
                (z.center[0] + z.radius_m * a.cos(), z.center[1] + z.radius_m * a.sin())
            })
            .collect()
    };
    let zone_color = RGBColor(214, 39, 40);
    for (k, z) in g.keep_out.iter().enumerate() {
        chart.draw_series([Polygon::new(disc(z), zone_color.mix(0.15).filled())]).map_err(pe)?;
        let edge = chart.draw_series([PathElement::new(disc(z), zone_color.stroke_width(1))]).map_err(pe)?;
        if k == 0 {
            edge.label("keep-out zone")
                .legend(move |(x, y)| Rectangle::new([(x + 3, y - 5), (x + 13, y + 5)], zone_color.mix(0.3).filled()));
        }
    }
    chart
        .draw_series([PathElement::new(
            wp.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>(),
            RGBColor(150, 150, 150).stroke_width(1),
        )])
        .map_err(pe)?;
    chart
        .draw_series(wp.iter().enumerate().map(|(j, p)| Circle::new((p[0], p[1]), 4, color_of(j).filled())))
        .map_err(pe)?;
    let label = |name: &str, at: (f64, f64)| Text::new(name.to_string(), at, ("sans-serif", 15).into_font());
    chart
        .draw_series([TriangleMarker::new((g.gbs[0], g.gbs[1]), 9, BLACK.filled())])
        .map_err(pe)?
        .label("GBS ψ_s")
        .legend(|(x, y)| TriangleMarker::new((x + 8, y), 6, BLACK.filled()));
    chart
        .draw_series([Rectangle::new(
            [(g.user[0] - 0.25, g.user[1] - 0.25), (g.user[0] + 0.25, g.user[1] + 0.25)],
            RGBColor(148, 103, 189).filled(),
        )])
        .map_err(pe)?
        .label("User ψ_d")
        .legend(|(x, y)| Rectangle::new([(x + 3, y - 5), (x + 13, y + 5)], RGBColor(148, 103, 189).filled()));
    let (dx, dy) = ((x1 - x0) * 0.02, (y1 - y0) * 0.03);
    chart
        .draw_series([
            label("GBS", (g.gbs[0] + dx, g.gbs[1] + 2.0 * dy)),
            label("User", (g.user[0] + dx, g.user[1] + 2.0 * dy)),
            label("start", (g.start[0] + dx, g.start[1] - dy)),
            label("end", (g.end[0] - 4.0 * dx, g.end[1] - dy)),
        ])
        .map_err(pe)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::MiddleRight)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(pe)?;

    // 3D view: plotters' 3D y axis is vertical, so (x, z, y).
    let z1 = (h * 1.25).max(1.0);
    let mut chart = ChartBuilder::on(&right)
        .caption(format!("3D view: ground x, y [m], altitude vertical (H = {h} m)"), ("sans-serif", 15))
        .margin(12)
        .build_cartesian_3d(x0..x1, 0.0..z1, y0..y1)
        .map_err(pe)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.45;
        p.yaw = 0.7;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(("sans-serif", 12))
        .light_grid_style(RGBColor(235, 235, 235))
        .max_light_lines(3)
        .draw()
        .map_err(pe)?;
    // The axes' names, beyond their ends (plotters' 3D axes have no descriptions).
    let font = || ("sans-serif", 14).into_font().color(&RGBColor(90, 90, 90));
    chart
        .draw_series([
            Text::new("x [m]".to_string(), (xm, 0.0, y1 + 0.2 * (y1 - y0)), font()),
            Text::new("y [m]".to_string(), (x1 + 0.08 * (x1 - x0), 0.0, ym), font()),
            Text::new("altitude [m]".to_string(), (x0, z1 * 1.08, y0), font()),
        ])
        .map_err(pe)?;
    chart
        .draw_series([PathElement::new(
            wp.iter().map(|p| (p[0], h, p[1])).collect::<Vec<_>>(),
            RGBColor(150, 150, 150).stroke_width(1),
        )])
        .map_err(pe)?;
    chart
        .draw_series(wp.iter().enumerate().map(|(j, p)| Circle::new((p[0], h, p[1]), 3, color_of(j).filled())))
        .map_err(pe)?;
    for (node, name, color) in [(g.gbs, "GBS", BLACK), (g.user, "User", RGBColor(148, 103, 189))] {
        chart
            .draw_series([PathElement::new(
                vec![(node[0], node[2], node[1]), (node[0], h, node[1])],
                color.mix(0.5).stroke_width(1),
            )])
            .map_err(pe)?;
        chart.draw_series([Circle::new((node[0], node[2], node[1]), 6, color.filled())]).map_err(pe)?;
        chart
            .draw_series([Text::new(
                name.to_string(),
                (node[0], node[2] + 0.08 * z1, node[1]),
                ("sans-serif", 14).into_font(),
            )])
            .map_err(pe)?;
    }

    // δ per slot, with the distances on a second axis; the bars reach 1, the distances
    // their largest value at 1 on their axis, and the legend sits in the band above.
    const HEADROOM: f64 = 1.4;
    let dmax = report.slots.d_su_m.iter().chain(&report.slots.d_du_m).copied().fold(0.0f64, f64::max) * 1.1;
    let mut chart = ChartBuilder::on(&bottom)
        .caption("Time splitting per slot: transmit δ_i (red), harvest 1 − δ_i (blue)", ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0.5..(n as f64 + 0.5), 0.0..HEADROOM)
        .map_err(pe)?
        .set_secondary_coord(0.5..(n as f64 + 0.5), 0.0..dmax.max(1.0) * HEADROOM);
    chart
        .configure_mesh()
        .x_desc("slot i")
        .y_desc("fraction of the slot")
        .x_label_formatter(&|x| format!("{}", x.round() as i64))
        .y_label_formatter(&|v| if *v <= 1.0 + 1e-9 { tick(*v) } else { String::new() })
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .disable_x_mesh()
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(pe)?;
    chart
        .configure_secondary_axes()
        .y_desc("distance [m]")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(pe)?;
    let red = delta_color(1.0);
    let blue = delta_color(0.0);
    chart
        .draw_series(solution.delta.iter().enumerate().map(|(i, &d)| {
            let x = i as f64 + 1.0;
            Rectangle::new([(x - 0.4, 0.0), (x + 0.4, d)], red.filled())
        }))
        .map_err(pe)?
        .label("transmit δ_i")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], red.filled()));
    chart
        .draw_series(solution.delta.iter().enumerate().map(|(i, &d)| {
            let x = i as f64 + 1.0;
            Rectangle::new([(x - 0.4, d), (x + 0.4, 1.0)], blue.mix(0.55).filled())
        }))
        .map_err(pe)?
        .label("harvest 1 − δ_i")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], blue.mix(0.55).filled()));
    let line = |v: &[f64]| v.iter().enumerate().map(|(i, &d)| (i as f64 + 1.0, d)).collect::<Vec<_>>();
    chart
        .draw_secondary_series(LineSeries::new(line(&report.slots.d_su_m), BLACK.stroke_width(2)))
        .map_err(pe)?
        .label("distance to GBS d_su")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    let purple = RGBColor(148, 103, 189);
    chart
        .draw_secondary_series(LineSeries::new(line(&report.slots.d_du_m), purple.stroke_width(2)))
        .map_err(pe)?
        .label("distance to user d_du")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], purple.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(pe)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_axis_gets_one_two_five_ticks_and_never_fewer_than_two() {
        let close =
            |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * y);
        let t = log_ticks(0.007, 2.3);
        assert!(close(&t, &[0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0]), "{t:?}");
        let t = log_ticks(1e-6, 4000.0);
        assert!(close(&t, &[1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1000.0]), "{t:?}");
        // Within one decade, between 1, 2 and 5: the ends.
        assert_eq!(log_ticks(2.5, 4.5), vec![2.5, 4.5]);
        assert_eq!(log_ticks(0.0, 1.0), vec![0.0, 1.0]);
    }

    #[test]
    fn a_line_chart_has_its_series_and_text() {
        let dir = std::env::temp_dir().join(format!("skyisles-chart-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let series = vec![
            Series { label: "GA".into(), style: 0, points: vec![(30.0, 10.0, 9.0, 11.0), (40.0, 20.0, 19.0, 21.0)] },
            Series {
                label: "IPSO".into(),
                style: 1,
                points: vec![(30.0, 12.0, f64::NAN, f64::NAN), (40.0, 18.0, 17.5, 18.5)],
            },
        ];
        let w = line_chart(&dir.join("chart"), "Test", "P_WPT [dBW]", "Σ D_d [Mbit]", &series, false).unwrap();
        let svg = std::fs::read_to_string(&w.svg).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        let texts: Vec<&str> =
            svg.split("<text").skip(1).filter_map(|t| Some(t[t.find('>')? + 1..t.find("</text>")?].trim())).collect();
        for text in ["GA", "IPSO", "Test", "P_WPT [dBW]"] {
            assert!(texts.contains(&text), "svg lacks {text}: {texts:?}");
        }
        let png = std::fs::read(&w.png).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(0.30000000000000004), "0.3");
        assert_eq!(tick(30.0), "30");
        assert_eq!(tick(2.5), "2.5");
        assert_eq!(tick(1234.4), "1234");
        assert_eq!(tick(0.0004), "4.0e-4");
        assert_eq!(tick(0.0), "0");
    }

    #[test]
    fn delta_colours_run_from_blue_to_red() {
        assert_eq!(delta_color(0.0), RGBColor(31, 119, 180));
        assert_eq!(delta_color(1.0), RGBColor(214, 39, 40));
        assert_eq!(delta_color(2.0), delta_color(1.0));
    }
}
