//! SVG figures like the paper's: each trajectory coloured by primitive with its candidate and
//! kept cuts (Fig. 9/11), each primitive's mean ± 2σ over its segments (Fig. 8/13/16), and
//! active cuts and library size per iteration (Fig. 7a).

use crate::data::Trajectory;
use crate::results::{Event, Iteration, Model};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// At most this many dimensions are drawn per figure (the first ones).
const MAX_PANELS: usize = 8;

type DrawResult<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// "(first 8 of 12 dimensions shown)" when not every dimension fits, else nothing.
fn shown_note(dims: usize) -> String {
    if dims > MAX_PANELS {
        format!(" (first {MAX_PANELS} of {dims} dimensions shown)")
    } else {
        String::new()
    }
}

fn color(k: usize) -> RGBColor {
    let c = Palette99::pick(k).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

/// Decimals a tick label needs on an axis spanning `lo..hi` with about five ticks: enough to
/// tell neighbouring ticks apart, none for large spans.
fn tick_decimals(lo: f64, hi: f64) -> usize {
    let step = ((hi - lo).abs() / 5.0).max(1e-12);
    (-step.log10().floor()).clamp(0.0, 6.0) as usize
}

/// A tick label with `decimals` decimals, without the "-0" that rounding a tiny negative
/// value gives.
fn tick_label(value: f64, decimals: usize) -> String {
    let text = format!("{value:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}
/// The axes of one chart, as every figure draws them: no grid, `ticks` (x, y) tick labels
/// printed with `decimals` (x, y) places ([`tick_label`]) at `label_size` points, and the axis
/// titles (the x title only where given).
struct Axes<'a> {
    ticks: (usize, usize),
    decimals: (usize, usize),
    label_size: u32,
    x_desc: Option<&'a str>,
    y_desc: &'a str,
}

impl Axes<'_> {
    /// Draws the axes on `chart`.
    fn draw(
        &self,
        chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    ) -> DrawResult<()> {
        let x_format = |v: &f64| tick_label(*v, self.decimals.0);
        let y_format = |v: &f64| tick_label(*v, self.decimals.1);
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh()
            .x_labels(self.ticks.0)
            .y_labels(self.ticks.1)
            .label_style(("sans-serif", self.label_size))
            .axis_desc_style(("sans-serif", 12))
            .x_label_formatter(&x_format)
            .y_label_formatter(&y_format)
            .y_desc(self.y_desc);
        if let Some(x_desc) = self.x_desc {
            mesh.x_desc(x_desc);
        }
        mesh.draw()?;
        Ok(())
    }
}

/// Pixels the y label area needs for tick labels of `lo..hi` with `decimals` decimals and,
/// with `titled`, a rotated axis title beside them (about 7 px a character, 12 px font).
fn y_area(lo: f64, hi: f64, decimals: usize, titled: bool) -> u32 {
    let widest = [lo, hi, (lo + hi) / 2.0]
        .iter()
        .map(|&v| tick_label(v, decimals).chars().count())
        .max()
        .unwrap_or(1) as u32;
    7 * widest + 14 + if titled { 18 } else { 0 }
}

/// One trajectory: every dimension over time, coloured by the primitive of each segment of the
/// most probable segmentation; candidate cuts thin grey, kept cuts black. A 2-D trajectory also
/// gets its path in the plane.
pub fn trajectory_svg(
    trajectory: &Trajectory,
    candidates: &[usize],
    model: &Model,
    index: usize,
) -> String {
    let mut svg = String::new();
    let segmentation = &model.segmentations[index];
    let dims = trajectory.dims().min(MAX_PANELS);
    let planar = trajectory.dims() == 2;
    let panels = dims + usize::from(planar);
    let height = 180 * dims + if planar { 360 } else { 0 };
    {
        let root = SVGBackend::with_string(&mut svg, (900, height as u32)).into_drawing_area();
        let _ = draw_trajectory(
            &root,
            trajectory,
            candidates,
            segmentation,
            dims,
            planar,
            panels,
        );
    }
    svg
}

fn draw_trajectory(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    trajectory: &Trajectory,
    candidates: &[usize],
    segmentation: &crate::results::TrajectorySegmentation,
    dims: usize,
    planar: bool,
    panels: usize,
) -> DrawResult<()> {
    root.fill(&WHITE)?;
    let (top, bottom) = if planar {
        root.split_vertically(180 * dims as u32)
    } else {
        (root.clone(), root.clone())
    };
    let areas = top.split_evenly((dims, 1));
    let _ = panels;
    let dt = trajectory.dt;
    let t_max = (trajectory.len() - 1) as f64 * dt;
    for (d, area) in areas.iter().enumerate() {
        let (lo, hi) = range_of((0..trajectory.len()).map(|t| trajectory.data[(t, d)]));
        let caption = if d == 0 {
            format!(
                "{} — {} primitives used, {} of {} cuts kept{}",
                trajectory.name,
                segmentation
                    .segments
                    .iter()
                    .map(|s| s.primitive)
                    .collect::<std::collections::BTreeSet<_>>()
                    .len(),
                segmentation.cuts.len(),
                candidates.len(),
                shown_note(trajectory.dims())
            )
        } else {
            String::new()
        };
        let decimals = tick_decimals(lo, hi);
        let (t_decimals, last) = (tick_decimals(0.0, t_max), d + 1 == dims);
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 14))
            .margin(6)
            .margin_right(16)
            .x_label_area_size(if last { 36 } else { 22 })
            .y_label_area_size(y_area(lo, hi, decimals, true))
            .build_cartesian_2d(0.0..t_max.max(dt), lo..hi)?;
        Axes {
            ticks: (8, 5),
            decimals: (t_decimals, decimals),
            label_size: 12,
            x_desc: last.then_some("time (s)"),
            y_desc: trajectory.columns[d].as_str(),
        }
        .draw(&mut chart)?;
        for &c in candidates {
            let x = c as f64 * dt;
            chart.draw_series(LineSeries::new(
                vec![(x, lo), (x, hi)],
                RGBColor(200, 200, 200).stroke_width(1),
            ))?;
        }
        for &c in &segmentation.cuts {
            let x = c as f64 * dt;
            chart.draw_series(LineSeries::new(
                vec![(x, lo), (x, hi)],
                BLACK.stroke_width(2),
            ))?;
        }
        for s in &segmentation.segments {
            let points: Vec<(f64, f64)> = (s.start..=s.end)
                .map(|t| (t as f64 * dt, trajectory.data[(t, d)]))
                .collect();
            chart.draw_series(LineSeries::new(points, color(s.primitive).stroke_width(2)))?;
        }
    }
    if planar {
        let (x_lo, x_hi) = range_of((0..trajectory.len()).map(|t| trajectory.data[(t, 0)]));
        let (y_lo, y_hi) = range_of((0..trajectory.len()).map(|t| trajectory.data[(t, 1)]));
        let (x_decimals, y_decimals) = (tick_decimals(x_lo, x_hi), tick_decimals(y_lo, y_hi));
        let mut chart = ChartBuilder::on(&bottom)
            .caption(
                "path (dots: kept cuts, crosses: dropped candidates)",
                ("sans-serif", 14),
            )
            .margin(6)
            .margin_right(16)
            .x_label_area_size(36)
            .y_label_area_size(y_area(y_lo, y_hi, y_decimals, true))
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
        Axes {
            ticks: (8, 6),
            decimals: (x_decimals, y_decimals),
            label_size: 12,
            x_desc: Some(trajectory.columns[0].as_str()),
            y_desc: trajectory.columns[1].as_str(),
        }
        .draw(&mut chart)?;
        for s in &segmentation.segments {
            let points: Vec<(f64, f64)> = (s.start..=s.end)
                .map(|t| (trajectory.data[(t, 0)], trajectory.data[(t, 1)]))
                .collect();
            chart.draw_series(LineSeries::new(points, color(s.primitive).stroke_width(2)))?;
        }
        let kept: std::collections::BTreeSet<usize> = segmentation.cuts.iter().copied().collect();
        for &c in candidates {
            let p = (trajectory.data[(c, 0)], trajectory.data[(c, 1)]);
            if kept.contains(&c) {
                chart.draw_series(std::iter::once(Circle::new(p, 4, BLACK.filled())))?;
            } else {
                chart.draw_series(std::iter::once(Cross::new(p, 3, RGBColor(150, 150, 150))))?;
            }
        }
    }
    root.present()?;
    Ok(())
}

/// Every primitive (rows) in every dimension (columns, at most `MAX_PANELS` = 8): the mean ± 2σ
/// band of its ProMP over the phase, in data units, with the segments assigned to it drawn thin.
pub fn primitives_svg(trajectories: &[Trajectory], model: &Model) -> String {
    let mut svg = String::new();
    let library = &model.library;
    let k = library.len();
    let dims = library.dims().min(MAX_PANELS);
    {
        let root =
            SVGBackend::with_string(&mut svg, ((240 * dims) as u32 + 40, (190 * k) as u32 + 20))
                .into_drawing_area();
        let _ = draw_primitives(&root, trajectories, model, dims);
    }
    svg
}

fn draw_primitives(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    trajectories: &[Trajectory],
    model: &Model,
    dims: usize,
) -> DrawResult<()> {
    root.fill(&WHITE)?;
    let library = &model.library;
    let areas = root.split_evenly((library.len(), dims));
    let steps = 100;
    let pre = &library.preprocessing;
    for (k, primitive) in library.primitives.iter().enumerate() {
        let mean = primitive.promp.mean_trajectory(steps)?;
        let covariances = primitive.promp.step_covariances(steps)?;
        // Segments of this primitive, phase-normalised.
        let mut segments: Vec<Vec<Vec<(f64, f64)>>> = vec![Vec::new(); dims];
        for (t, segmentation) in model.segmentations.iter().enumerate() {
            for s in segmentation.segments.iter().filter(|s| s.primitive == k) {
                let n = s.end - s.start;
                for d in 0..dims {
                    let origin = if library.scorer.translation_invariant {
                        trajectories[t].data[(s.start, d)] - pre.offset[d]
                    } else {
                        0.0
                    };
                    segments[d].push(
                        (s.start..=s.end)
                            .map(|r| {
                                (
                                    (r - s.start) as f64 / n as f64,
                                    trajectories[t].data[(r, d)] - origin,
                                )
                            })
                            .collect(),
                    );
                }
            }
        }
        for d in 0..dims {
            let area = &areas[k * dims + d];
            let band: Vec<(f64, f64, f64)> = (0..steps)
                .map(|i| {
                    let z = i as f64 / (steps - 1) as f64;
                    let sigma = covariances[i][(d, d)].max(0.0).sqrt() * pre.scale[d];
                    (z, pre.restore(d, mean[(i, d)]), 2.0 * sigma)
                })
                .collect();
            let (lo, hi) = range_of(
                band.iter()
                    .flat_map(|&(_, m, s)| [m - s, m + s])
                    .chain(segments[d].iter().flatten().map(|p| p.1)),
            );
            let title = if d == 0 {
                format!(
                    "primitive {k} (λ = {:.2}, {} segments){}",
                    primitive.weight,
                    primitive.duration.count,
                    if k == 0 {
                        shown_note(library.dims())
                    } else {
                        String::new()
                    }
                )
            } else {
                String::new()
            };
            let decimals = tick_decimals(lo, hi);
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 12))
                .margin(4)
                .margin_right(14)
                .x_label_area_size(34)
                .y_label_area_size(y_area(lo, hi, decimals, true))
                .build_cartesian_2d(0.0..1.0, lo..hi)?;
            Axes {
                ticks: (3, 4),
                decimals: (1, decimals),
                label_size: 11,
                x_desc: Some("phase"),
                y_desc: library.columns[d].as_str(),
            }
            .draw(&mut chart)?;
            let c = color(k);
            let mut outline: Vec<(f64, f64)> = band.iter().map(|&(z, m, s)| (z, m + s)).collect();
            outline.extend(band.iter().rev().map(|&(z, m, s)| (z, m - s)));
            chart.draw_series(std::iter::once(Polygon::new(outline, c.mix(0.25).filled())))?;
            for segment in &segments[d] {
                chart.draw_series(LineSeries::new(
                    segment.clone(),
                    RGBColor(90, 90, 90).mix(0.5),
                ))?;
            }
            chart.draw_series(LineSeries::new(
                band.iter().map(|&(z, m, _)| (z, m)),
                c.stroke_width(2),
            ))?;
        }
    }
    root.present()?;
    Ok(())
}

/// The objective `log p` (Eq. 6, as `Iteration::log_likelihood`), mean active cuts per
/// trajectory and library size per iteration (paper Fig. 7a), one panel each over integer
/// iterations, with the iterations' [`Event`]s marked on the library size: a size G-means
/// proposed and the objective accepted, a proposal rejected, components the EM-GMM dropped,
/// the stop.
pub fn history_svg(history: &[Iteration]) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 720)).into_drawing_area();
        let _ = draw_history(&root, history);
    }
    svg
}

fn draw_history(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    history: &[Iteration],
) -> DrawResult<()> {
    root.fill(&WHITE)?;
    let areas = root.split_evenly((3, 1));
    let last = history
        .iter()
        .map(|it| it.iteration)
        .max()
        .unwrap_or(0)
        .max(1) as i32;
    let log_p: Vec<(i32, f64)> = history
        .iter()
        .filter(|it| it.log_likelihood.is_finite())
        .map(|it| (it.iteration as i32, it.log_likelihood))
        .collect();
    let cuts: Vec<(i32, f64)> = history
        .iter()
        .map(|it| {
            (
                it.iteration as i32,
                it.active_cuts.iter().sum::<usize>() as f64 / it.active_cuts.len().max(1) as f64,
            )
        })
        .collect();
    let sizes: Vec<(i32, f64)> = history
        .iter()
        .map(|it| (it.iteration as i32, it.primitives as f64))
        .collect();
    let has_events = EVENT_MARKS
        .iter()
        .any(|(_, _, matches)| history.iter().any(|it| it.events.iter().any(matches)));
    let panels = [
        (
            log_p,
            "log p = Σ log Z (Eq. 6), before the library's cost",
            "log p",
        ),
        (cuts, "active cuts per trajectory", "cuts"),
        (sizes, "primitives", "primitives"),
    ];
    // Each panel's y range and tick decimals; one label width for all, so the x axes align.
    let axes: Vec<(f64, f64, usize)> = panels
        .iter()
        .enumerate()
        .map(|(index, (series, ..))| {
            let (lo, hi) = if index == 0 {
                range_of(series.iter().map(|p| p.1))
            } else {
                (0.0, range_of(series.iter().map(|p| p.1)).1.max(1.0))
            };
            // The bottom panel's legend sits in its upper part, above the data.
            let hi = if index == 2 && has_events {
                (hi * LEGEND_HEADROOM).ceil()
            } else {
                hi
            };
            let decimals = tick_decimals(lo, hi);
            (
                lo,
                hi,
                if index == 0 {
                    decimals
                } else {
                    decimals.min(1)
                },
            )
        })
        .collect();
    let width = axes
        .iter()
        .map(|&(lo, hi, decimals)| y_area(lo, hi, decimals, true))
        .max()
        .unwrap_or(40);
    for (index, ((area, (series, label, axis)), (lo, hi, decimals))) in
        areas.iter().zip(panels).zip(axes).enumerate()
    {
        let bottom = index == 2;
        let mut chart = ChartBuilder::on(area)
            .caption(label, ("sans-serif", 14))
            .margin(8)
            .margin_right(20)
            .x_label_area_size(if bottom { 40 } else { 24 })
            .y_label_area_size(width)
            .build_cartesian_2d(0..last, lo..hi)?;
        let y_format = |v: &f64| tick_label(*v, decimals);
        let mut mesh = chart.configure_mesh();
        mesh.x_labels((last as usize + 1).min(16))
            .y_labels(5)
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 12))
            .y_label_formatter(&y_format)
            .y_desc(axis);
        if bottom {
            mesh.x_desc("iteration (0 = EM-GMM baseline)");
        }
        mesh.draw()?;
        chart.draw_series(LineSeries::new(series.clone(), BLUE.stroke_width(2)))?;
        chart.draw_series(series.iter().map(|&p| Circle::new(p, 3, BLUE.filled())))?;
        if !bottom {
            continue;
        }
        let mut any = false;
        for (name, colour, matches) in EVENT_MARKS {
            let marks: Vec<(i32, f64)> = history
                .iter()
                .filter(|it| it.events.iter().any(matches))
                .map(|it| (it.iteration as i32, it.primitives as f64))
                .collect();
            if marks.is_empty() {
                continue;
            }
            any = true;
            chart
                .draw_series(
                    marks
                        .into_iter()
                        .map(move |p| TriangleMarker::new(p, 7, colour.filled())),
                )?
                .label(name)
                .legend(move |(x, y)| TriangleMarker::new((x + 8, y), 6, colour.filled()));
        }
        if any {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK.mix(0.3))
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

/// How much higher than the largest library size the primitives panel of [`history_svg`]
/// reaches when it has a legend, so that the legend (upper right) covers no data.
const LEGEND_HEADROOM: f64 = 1.8;

/// How [`history_svg`] marks each kind of event: legend, colour, which events.
type EventMark = (&'static str, RGBColor, fn(&Event) -> bool);

const EVENT_MARKS: [EventMark; 5] = [
    (
        "library move (split, divide or remove), accepted",
        RGBColor(120, 40, 190),
        |e| matches!(e, Event::LibraryMove { .. }),
    ),
    (
        "size changed (G-means, accepted)",
        RGBColor(0, 150, 60),
        |e| matches!(e, Event::SizeChanged { .. }),
    ),
    ("G-means proposal rejected", RGBColor(230, 140, 0), |e| {
        matches!(e, Event::ProposalRejected { .. })
    }),
    (
        "components dropped by the EM-GMM",
        RGBColor(200, 30, 30),
        |e| matches!(e, Event::ComponentsDropped { .. }),
    ),
    ("stopped: the M-step would lower log p", BLACK, |e| {
        matches!(e, Event::Stopped { .. })
    }),
];

/// Generated trajectories (coloured by primitive) over the training demonstrations (grey),
/// one panel per generated trajectory (two panels a row), every panel on the same axes: the
/// path in the plane of the first two dimensions, or the first dimension over time (sampling
/// interval `dt`) for 1-D data. Each executed primitive is one polyline, rows
/// `starts[i] ..= starts[i + 1]` of its trajectory, coloured by `sequences[s][i]`.
/// Demonstrations with too few columns are left out.
pub fn samples_svg(
    demonstrations: &[Trajectory],
    samples: &[crate::sequencing::Executed],
    sequences: &[Vec<usize>],
    dt: f64,
) -> String {
    let mut svg = String::new();
    let columns = samples.len().clamp(1, 2);
    let rows = samples.len().max(1).div_ceil(columns);
    {
        let root = SVGBackend::with_string(
            &mut svg,
            (
                if columns == 1 { 900 } else { 1000 },
                40 + 480 * rows as u32,
            ),
        )
        .into_drawing_area();
        let _ = draw_samples(
            &root,
            demonstrations,
            samples,
            sequences,
            dt,
            (rows, columns),
        );
    }
    svg
}

fn draw_samples(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    demonstrations: &[Trajectory],
    samples: &[crate::sequencing::Executed],
    sequences: &[Vec<usize>],
    dt: f64,
    grid: (usize, usize),
) -> DrawResult<()> {
    root.fill(&WHITE)?;
    let root = root.titled(
        "generated trajectories (colour: primitive) over the demonstrations (grey)",
        ("sans-serif", 16),
    )?;
    let planar = !samples.is_empty() && samples.iter().all(|s| s.trajectory.ncols() >= 2);
    let needed = if planar { 2 } else { 1 };
    let dt = if dt.is_finite() && dt > 0.0 { dt } else { 1.0 };
    let point = |m: &faer::Mat<f64>, t: usize| {
        if planar {
            (m[(t, 0)], m[(t, 1)])
        } else {
            (t as f64 * dt, m[(t, 0)])
        }
    };
    let names = demonstrations.first().map(|d| d.columns.clone());
    let (x_name, y_name) = match (&names, planar) {
        (Some(c), true) if c.len() >= 2 => (c[0].clone(), c[1].clone()),
        (Some(c), false) if !c.is_empty() => ("time (s)".to_string(), c[0].clone()),
        (_, true) => ("dimension 0".to_string(), "dimension 1".to_string()),
        (_, false) => ("time (s)".to_string(), "dimension 0".to_string()),
    };
    let demonstrations: Vec<&faer::Mat<f64>> = demonstrations
        .iter()
        .map(|d| &d.data)
        .filter(|m| m.ncols() >= needed)
        .collect();
    let points: Vec<(f64, f64)> = demonstrations
        .iter()
        .copied()
        .chain(
            samples
                .iter()
                .map(|s| &s.trajectory)
                .filter(|m| m.ncols() >= needed),
        )
        .flat_map(|m| (0..m.nrows()).map(move |t| point(m, t)))
        .collect();
    let (x_lo, x_hi) = range_of(points.iter().map(|p| p.0));
    let (y_lo, y_hi) = range_of(points.iter().map(|p| p.1));
    let (x_decimals, y_decimals) = (tick_decimals(x_lo, x_hi), tick_decimals(y_lo, y_hi));
    let areas = root.split_evenly(grid);
    let panels = samples.len().max(1);
    for (index, area) in areas.iter().enumerate().take(panels) {
        let caption = match sequences.get(index) {
            Some(sequence) if samples.len() > 1 => format!(
                "sample {}: primitives {}",
                index + 1,
                sequence
                    .iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Some(sequence) => format!(
                "primitives {}",
                sequence
                    .iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            None => "no generated trajectory".to_string(),
        };
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 14))
            .margin(8)
            .margin_right(20)
            .x_label_area_size(40)
            .y_label_area_size(y_area(y_lo, y_hi, y_decimals, true))
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
        Axes {
            ticks: (6, 6),
            decimals: (x_decimals, y_decimals),
            label_size: 12,
            x_desc: Some(x_name.as_str()),
            y_desc: y_name.as_str(),
        }
        .draw(&mut chart)?;
        for demo in &demonstrations {
            chart.draw_series(LineSeries::new(
                (0..demo.nrows()).map(|t| point(demo, t)),
                RGBColor(200, 200, 200),
            ))?;
        }
        let (Some(sample), Some(sequence)) = (samples.get(index), sequences.get(index)) else {
            continue;
        };
        let rows = sample.trajectory.nrows();
        if rows == 0 || sample.trajectory.ncols() < needed {
            continue;
        }
        for (i, &start) in sample.starts.iter().enumerate() {
            let end = sample
                .starts
                .get(i + 1)
                .copied()
                .unwrap_or(rows - 1)
                .min(rows - 1);
            if start > end {
                continue;
            }
            let k = sequence.get(i).copied().unwrap_or(i);
            chart.draw_series(LineSeries::new(
                (start..=end).map(|t| point(&sample.trajectory, t)),
                color(k).stroke_width(2),
            ))?;
        }
        // The start of the generated trajectory.
        chart.draw_series(std::iter::once(Circle::new(
            point(&sample.trajectory, 0),
            4,
            BLACK.filled(),
        )))?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(iteration: usize, primitives: usize, events: Vec<Event>) -> Iteration {
        Iteration {
            iteration,
            log_likelihood: iteration as f64,
            primitives,
            active_cuts: vec![3, 2],
            seconds: 0.0,
            note: Event::describe_all(&events),
            events,
            tempered: None,
        }
    }

    #[test]
    fn tick_labels_have_the_decimals_their_axis_needs_and_no_negative_zero() {
        assert_eq!(tick_decimals(-0.18, 0.02), 2);
        assert_eq!(tick_decimals(0.0, 1.0), 1);
        assert_eq!(tick_decimals(-3.1e4, -2.9e4), 0);
        assert_eq!(tick_label(-0.0001, 1), "0.0");
        assert_eq!(tick_label(-0.0, 0), "0");
        assert_eq!(tick_label(-0.25, 2), "-0.25");
        assert_eq!(tick_label(170.4, 0), "170");
        // Wider labels and a title need a wider label area.
        assert!(y_area(-30000.0, -29000.0, 0, true) > y_area(0.0, 1.0, 1, true));
        assert!(y_area(0.0, 1.0, 1, true) > y_area(0.0, 1.0, 1, false));
    }

    #[test]
    fn every_generated_trajectory_gets_its_own_panel() {
        let line = |shift: f64| crate::sequencing::Executed {
            trajectory: faer::Mat::from_fn(11, 2, |t, d| shift + t as f64 * (d + 1) as f64),
            dt: 0.1,
            starts: vec![0, 5],
        };
        let samples = [line(0.0), line(1.0), line(2.0)];
        let sequences = [vec![0, 1], vec![1, 0], vec![1, 1]];
        let svg = samples_svg(&[], &samples, &sequences, 0.1);
        for caption in [
            "sample 1: primitives 0, 1",
            "sample 2: primitives 1, 0",
            "sample 3: primitives 1, 1",
        ] {
            assert!(svg.contains(caption), "{caption}: {svg}");
        }
        let one = samples_svg(&[], &samples[..1], &sequences[..1], 0.1);
        assert!(one.contains("primitives 0, 1") && !one.contains("sample 1"));
    }

    #[test]
    fn the_history_shows_log_p_over_whole_iterations() {
        let mut history: Vec<Iteration> = (0..5).map(|i| record(i, 4, vec![])).collect();
        for (i, it) in history.iter_mut().enumerate() {
            it.log_likelihood = -31_000.0 + 400.0 * i as f64;
        }
        let svg = history_svg(&history);
        assert!(svg.contains("log p = Σ log Z (Eq. 6"), "{svg}");
        // Tick labels (plotters writes each text on a line of its own): the objective's axis,
        // whole iterations only on the x axes, no "-0".
        let texts: Vec<&str> = svg.lines().map(str::trim).collect();
        assert!(
            texts.contains(&"-30000") || texts.contains(&"-29500"),
            "{svg}"
        );
        assert!(texts.contains(&"3"), "{svg}");
        assert!(!texts.contains(&"2.5") && !texts.contains(&"0.5"), "{svg}");
        assert!(!texts.contains(&"-0") && !texts.contains(&"-0.0"));
    }

    #[test]
    fn the_history_marks_its_events_and_only_those() {
        let history = vec![
            record(0, 4, vec![]),
            record(
                1,
                3,
                vec![Event::SizeChanged {
                    from: 4,
                    proposed: 3,
                    to: 3,
                    dropped: 0,
                    gain: 1.0,
                }],
            ),
            record(2, 3, vec![Event::Stopped { from: 2.0, to: 1.0 }]),
            record(
                3,
                4,
                vec![Event::LibraryMove {
                    action: crate::results::LibraryMove::Split(1),
                    from: 3,
                    to: 4,
                    gain: 5.0,
                }],
            ),
        ];
        let svg = history_svg(&history);
        assert!(svg.contains("size changed (G-means, accepted)"), "{svg}");
        assert!(svg.contains("stopped: the M-step would lower log p"));
        assert!(svg.contains("library move (split, divide or remove), accepted"));
        // The legend's headroom: the primitives axis reaches above the largest size (4).
        let texts: Vec<&str> = svg.lines().map(str::trim).collect();
        assert!(texts.contains(&"6"), "{svg}");
        assert!(!svg.contains("proposal rejected"));
        assert!(!svg.contains("components dropped"));
        // Without events, no legend at all.
        let quiet = history_svg(&[record(0, 4, vec![]), record(1, 4, vec![])]);
        assert!(!quiet.contains("size changed"));
    }
}
