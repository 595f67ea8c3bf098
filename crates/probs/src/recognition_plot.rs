//! The SVG figure of online recognition ([`Library::recognize_samples`]): the stream's
//! dimensions over time, coloured by the most probable running primitive at each sample, and
//! below them each primitive's probability `p(k running at t | y_0 … y_t)`.
//!
//! [`Library::recognize_samples`]: crate::Library::recognize_samples

use crate::data::Trajectory;
use crate::recognition::Recognition;
use plotters::prelude::*;

/// At most this many dimensions are drawn (the first ones).
const MAX_PANELS: usize = 6;

type DrawResult<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn color(k: usize) -> RGBColor {
    let c = Palette99::pick(k).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// The figure of `recognition` over the (prepared) `trajectory`; `candidates` are drawn as
/// thin grey lines. An empty trajectory gives an empty figure.
pub fn recognition_svg(
    trajectory: &Trajectory,
    candidates: &[usize],
    recognition: &Recognition,
) -> String {
    let mut svg = String::new();
    let dims = trajectory.dims().min(MAX_PANELS);
    let height = 160 * dims + 260;
    {
        let root = SVGBackend::with_string(&mut svg, (900, height as u32)).into_drawing_area();
        if trajectory.len() >= 2 && recognition.len() == trajectory.len() {
            let _ = draw(&root, trajectory, candidates, recognition, dims);
        }
    }
    svg
}

fn draw(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    trajectory: &Trajectory,
    candidates: &[usize],
    recognition: &Recognition,
    dims: usize,
) -> DrawResult<()> {
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(160 * dims as u32);
    let dt = trajectory.dt;
    let t_max = (trajectory.len() - 1) as f64 * dt;
    let labels = recognition.most_probable();
    for (d, area) in top.split_evenly((dims, 1)).iter().enumerate() {
        let values = (0..trajectory.len()).map(|t| trajectory.data[(t, d)]);
        let lo = values.clone().fold(f64::INFINITY, f64::min);
        let hi = values.fold(f64::NEG_INFINITY, f64::max);
        let pad = ((hi - lo) * 0.05).max(1e-9);
        let caption = if d == 0 {
            format!(
                "{} — online: most probable running primitive",
                trajectory.name
            )
        } else {
            String::new()
        };
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 14))
            .margin(6)
            .x_label_area_size(24)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_max.max(dt), (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .y_desc(trajectory.columns[d].as_str())
            .draw()?;
        for &c in candidates {
            let x = c as f64 * dt;
            chart.draw_series(LineSeries::new(
                vec![(x, lo - pad), (x, hi + pad)],
                RGBColor(210, 210, 210).stroke_width(1),
            ))?;
        }
        for t in 1..trajectory.len() {
            let points = vec![
                ((t - 1) as f64 * dt, trajectory.data[(t - 1, d)]),
                (t as f64 * dt, trajectory.data[(t, d)]),
            ];
            chart.draw_series(LineSeries::new(points, color(labels[t]).stroke_width(2)))?;
        }
    }
    let mut chart = ChartBuilder::on(&bottom)
        .caption(
            "p(primitive k running at t | samples up to t)",
            ("sans-serif", 14),
        )
        .margin(6)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t_max.max(dt), 0.0..1.02)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("time")
        .y_desc("probability")
        .draw()?;
    for k in 0..recognition.primitives {
        let points: Vec<(f64, f64)> = (0..recognition.len())
            .map(|t| (t as f64 * dt, recognition.at(t)[k]))
            .collect();
        chart
            .draw_series(LineSeries::new(points, color(k).stroke_width(2)))?
            .label(format!("primitive {k}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color(k)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}
