//! Charts as SVG text, drawn with plotters' SVG backend: lines against time with marked instants,
//! planar paths with obstacle outlines, bars. The text is left to the browser (no font is read
//! here); plotters estimates the labels' sizes for the layout.

use anyhow::{Result, anyhow};
use plotters::prelude::*;

/// Distinguishable colours (Okabe-Ito, then a few more), cycled.
const PALETTE: [RGBColor; 10] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(100, 100, 100),
    RGBColor(160, 40, 40),
    RGBColor(60, 60, 160),
    RGBColor(140, 140, 0),
];

/// The i-th colour of the palette.
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// One line of a chart. `NaN` values break the line (a UAV not alive, a figure undefined).
pub struct Series {
    pub name: String,
    pub colour: RGBColor,
    pub points: Vec<(f64, f64)>,
    /// Thinner and lighter: a reference (the commanded velocity, the epoch).
    pub thin: bool,
}

/// A marked instant on a time axis: a vertical line with a short label at the top.
pub struct Marker {
    pub t: f64,
    pub label: String,
    pub colour: RGBColor,
}

/// A marked point on a planar chart (where the leader was at a topology switch or a fault).
pub struct PointMark {
    pub at: (f64, f64),
    pub label: String,
    pub colour: RGBColor,
}

/// The axes' titles and the chart's size.
pub struct Axes<'a> {
    pub x: &'a str,
    pub y: &'a str,
    pub size: (u32, u32),
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting: {e:?}")
}

/// At most about `max` points per series for the page: the min and the max of each bucket, in
/// time order, so that spikes survive the thinning.
pub fn thin(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    let bucket = points.len().div_ceil(max / 2).max(1);
    if bucket <= 2 {
        return points.to_vec();
    }
    let mut out = Vec::with_capacity(max + 2);
    for chunk in points.chunks(bucket) {
        let finite = chunk.iter().filter(|p| p.1.is_finite());
        let lo = finite.clone().min_by(|a, b| a.1.total_cmp(&b.1));
        let hi = finite.max_by(|a, b| a.1.total_cmp(&b.1));
        match (lo, hi) {
            (Some(&lo), Some(&hi)) if lo.0 <= hi.0 => out.extend([lo, hi]),
            (Some(&lo), Some(&hi)) => out.extend([hi, lo]),
            // A bucket with nothing defined keeps the break in the line.
            _ => out.push((chunk[0].0, f64::NAN)),
        }
    }
    out
}

/// The finite range of some values, widened a little (and made non-empty).
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

/// The runs of finite points of a series, each to be drawn as one line.
fn segments(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    points.split(|p| !p.1.is_finite() || !p.0.is_finite()).filter(|s| !s.is_empty()).map(<[_]>::to_vec).collect()
}

/// Lines against time, with marked instants.
pub fn time_chart(axes: &Axes, series: &[Series], markers: &[Marker], y_from_zero: bool) -> Result<String> {
    let (x0, x1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (mut y0, y1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    if y_from_zero && y0 > 0.0 {
        y0 = 0.0;
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, axes.size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .margin_top(22)
            .x_label_area_size(38)
            .y_label_area_size(62)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(axes.x)
            .y_desc(axes.y)
            .label_style(("sans-serif", 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        // Labels in four staggered rows, so that instants close together stay readable.
        for (i, m) in markers.iter().filter(|m| m.t >= x0 && m.t <= x1).enumerate() {
            chart
                .draw_series(std::iter::once(PathElement::new(vec![(m.t, y0), (m.t, y1)], m.colour.stroke_width(1))))
                .map_err(err)?;
            let style = ("sans-serif", 11).into_font().color(&m.colour);
            let label = EmptyElement::at((m.t, y1)) + Text::new(m.label.clone(), (3, 2 + 12 * (i as i32 % 4)), style);
            chart.plotting_area().draw(&label).map_err(err)?;
        }
        draw_lines(&mut chart, series)?;
        legend(&mut chart, named(series))?;
    }
    Ok(svg)
}

/// How many series have a legend entry.
fn named(series: &[Series]) -> usize {
    series.iter().filter(|s| !s.name.is_empty()).count()
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_lines<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, series: &[Series]) -> Result<()> {
    for s in series {
        let style = if s.thin { s.colour.mix(0.8).stroke_width(1) } else { s.colour.stroke_width(2) };
        let mut first = true;
        for seg in segments(&s.points) {
            let drawn = chart.draw_series(LineSeries::new(seg, style)).map_err(err)?;
            if std::mem::take(&mut first) && !s.name.is_empty() {
                let c = s.colour;
                drawn
                    .label(s.name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
            }
        }
    }
    Ok(())
}

fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, n: usize) -> Result<()> {
    if n > 1 {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// A planar view (top: x-y, side: x-z) of paths, with outlines (obstacles) and marked points.
/// The two axes have the same scale, so distances and shapes are true.
pub fn plane_chart(axes: &Axes, paths: &[Series], outlines: &[Vec<(f64, f64)>], marks: &[PointMark]) -> Result<String> {
    let xs = paths.iter().flat_map(|s| s.points.iter().map(|p| p.0)).chain(outlines.iter().flatten().map(|p| p.0));
    let ys = paths.iter().flat_map(|s| s.points.iter().map(|p| p.1)).chain(outlines.iter().flatten().map(|p| p.1));
    let ((mut x0, mut x1), (mut y0, mut y1)) = (range(xs), range(ys));
    // Same metres per pixel on both axes (the plotting area is about the chart less its labels).
    let (w, h) = ((axes.size.0 - 90) as f64, (axes.size.1 - 70) as f64);
    let scale = ((x1 - x0) / w).max((y1 - y0) / h);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (x0, x1, y0, y1) = (cx - scale * w / 2.0, cx + scale * w / 2.0, cy - scale * h / 2.0, cy + scale * h / 2.0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, axes.size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(38)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(axes.x)
            .y_desc(axes.y)
            .label_style(("sans-serif", 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        for o in outlines {
            chart
                .draw_series(std::iter::once(Polygon::new(o.clone(), RGBColor(120, 120, 120).mix(0.35).filled())))
                .map_err(err)?;
        }
        draw_lines(&mut chart, paths)?;
        for m in marks {
            let c = m.colour;
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(m.at)
                        + Circle::new((0, 0), 4, c.filled())
                        + Text::new(m.label.clone(), (6, -12), ("sans-serif", 11).into_font().color(&c)),
                ))
                .map_err(err)?;
        }
        legend(&mut chart, named(paths))?;
    }
    Ok(svg)
}

/// Grouped bars: one group per category, one bar per series in it.
pub fn bar_chart(axes: &Axes, categories: &[String], series: &[(String, RGBColor, Vec<f64>)]) -> Result<String> {
    let n = series.len().max(1) as f64;
    let top = series.iter().flat_map(|s| s.2.iter().copied()).filter(|v| v.is_finite()).fold(0.0, f64::max);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, axes.size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(38)
            .y_label_area_size(62)
            .build_cartesian_2d(-0.5..categories.len() as f64 - 0.5, 0.0..(top * 1.1).max(1e-9))
            .map_err(err)?;
        let names = categories.to_vec();
        chart
            .configure_mesh()
            .x_desc(axes.x)
            .y_desc(axes.y)
            .disable_x_mesh()
            .x_labels(categories.len().max(1))
            .x_label_formatter(&move |x: &f64| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    names.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        for (k, (name, c, values)) in series.iter().enumerate() {
            let width = 0.8 / n;
            let bars = values.iter().enumerate().map(|(i, v)| {
                let left = i as f64 - 0.4 + k as f64 * width;
                Rectangle::new([(left, 0.0), (left + width * 0.92, *v)], c.filled())
            });
            let c = *c;
            chart
                .draw_series(bars)
                .map_err(err)?
                .label(name.clone())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
        }
        legend(&mut chart, series.len())?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_the_extremes_in_time_order() {
        let pts: Vec<(f64, f64)> = (0..1000).map(|k| (k as f64, if k == 517 { 9.0 } else { (k % 7) as f64 })).collect();
        let thinned = thin(&pts, 100);
        assert!(thinned.len() <= 102, "{}", thinned.len());
        assert!(thinned.contains(&(517.0, 9.0)), "the spike survives");
        assert!(thinned.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
        assert_eq!(thin(&pts[..50], 100), pts[..50].to_vec(), "short series untouched");
    }

    #[test]
    fn a_nan_breaks_the_line() {
        let segs = segments(&[(0.0, 1.0), (1.0, 2.0), (2.0, f64::NAN), (3.0, 1.0)]);
        assert_eq!(segs, [vec![(0.0, 1.0), (1.0, 2.0)], vec![(3.0, 1.0)]]);
    }

    #[test]
    fn a_chart_is_one_svg_with_its_labels() {
        let s = Series { name: "uav1".into(), colour: colour(0), points: vec![(0.0, 0.0), (1.0, 1.0)], thin: false };
        let m = Marker { t: 0.5, label: "fault 0".into(), colour: colour(1) };
        let svg = time_chart(&Axes { x: "t (s)", y: "e (m)", size: (400, 200) }, &[s], &[m], true).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{svg}");
        assert!(svg.contains("t (s)") && svg.contains("fault 0"));
    }
}
