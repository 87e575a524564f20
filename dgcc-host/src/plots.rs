//! Figures (plotters, PNG and SVG): RMS3D(t) per algorithm for Exp. 1-4
//! (paper Fig. 6), UAV3's RMS3D(t) with the fault windows shaded (Fig. 7),
//! the mean per period as grouped bars (Fig. 8), and the sensitivity sweep
//! (Fig. 9 and the process-noise reading of spec §8).
//!
//! Text is rendered with plotters' `ab_glyph` route from a font the build
//! carries (`assets/fonts/DejaVuSans.ttf`, DejaVu Sans, under the Bitstream
//! Vera / DejaVu licence beside it), registered as `sans-serif`: drawing a
//! figure needs no fontconfig, no system font and nothing from a system
//! package manager.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::dataset::PeriodName;
use crate::montecarlo::{Acc, SummaryRow, Task};
use crate::sim::{CONCURRENT_WINDOW, UB_FAULT_WINDOW, UU_FAULT_WINDOW};

/// One point of the sweep: a parameter value and one period's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    /// Parameter name.
    pub param: &'static str,
    /// Its value.
    pub value: f64,
    /// Period name.
    pub period: PeriodName,
    /// Mean RMS3D(t) of UAV3 over the period, m.
    pub mean: f64,
    /// Share of epochs at the floor, U-U.
    pub floor_uu: Option<f64>,
    /// Share of epochs at the floor, U-B.
    pub floor_ub: Option<f64>,
    /// Mean lambda, U-U.
    pub lambda_uu: Option<f64>,
    /// Mean lambda, U-B.
    pub lambda_ub: Option<f64>,
}

const COLORS: [RGBColor; 8] = [
    RGBColor(120, 120, 120), // S-EKF grey
    RGBColor(31, 119, 180),  // blue
    RGBColor(255, 127, 14),  // orange
    RGBColor(44, 160, 44),   // green
    RGBColor(148, 103, 189), // purple
    RGBColor(214, 39, 40),   // red (DGCC-AKF in Table 5's order is last)
    RGBColor(140, 86, 75),   // brown
    RGBColor(23, 190, 207),  // cyan
];

fn color_of(name: &str) -> RGBColor {
    match name {
        "s-ekf" => COLORS[0],
        "d-ekf" => COLORS[1],
        "d-akf" => COLORS[2],
        "dcc-akf" => COLORS[3],
        "dg-akf" => COLORS[4],
        "dgcc-akf" => COLORS[5],
        "vbakf" => COLORS[6],
        _ => COLORS[7],
    }
}

fn label_of(name: &str) -> &str {
    dgcc_core::Algorithm::from_name(name).map_or(name, |a| a.label())
}

type Res = Result<(), String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("plot: {e}")
}

/// A line series for a chart.
struct Line<'a> {
    name: String,
    color: RGBColor,
    xs: &'a [f64],
    ys: Vec<f64>,
    width: u32,
}

/// A time-series panel with log y and optional shaded windows.
fn series_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    lines: &[Line<'_>],
    shade: &[([f64; 2], &str)],
    xlabel: &str,
) -> Res
where
    DB::ErrorType: 'static,
{
    let x_max = lines
        .iter()
        .flat_map(|l| l.xs.iter().copied())
        .fold(1.0f64, f64::max);
    let ys = lines
        .iter()
        .flat_map(|l| l.ys.iter().copied())
        .filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = ys.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() {
        (lo * 0.8, hi * 1.3)
    } else {
        (0.1, 10.0)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..x_max, (lo..hi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc("RMS3D (m), log scale")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .y_label_formatter(&|v| {
            if *v >= 10.0 {
                format!("{v:.0}")
            } else if *v >= 1.0 {
                format!("{v:.1}")
            } else {
                format!("{v:.2}")
            }
        })
        .draw()
        .map_err(err)?;
    for (w, name) in shade {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(w[0], lo), (w[1], hi)],
                RGBColor(255, 210, 120).mix(0.35).filled(),
            )))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                name.to_string(),
                (w[0] + 2.0, hi / 1.15),
                ("sans-serif", 15),
            )))
            .map_err(err)?;
    }
    for l in lines {
        let pts =
            l.xs.iter()
                .zip(&l.ys)
                .filter(|(_, y)| y.is_finite() && **y > 0.0)
                .map(|(x, y)| (*x, *y));
        let style = l.color.stroke_width(l.width);
        let c = l.color;
        chart
            .draw_series(LineSeries::new(pts, style))
            .map_err(err)?
            .label(l.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Smooths a series by a centred moving mean of `w` epochs (plots only).
fn smooth(ys: &[f64], w: usize) -> Vec<f64> {
    if w <= 1 {
        return ys.to_vec();
    }
    let h = w / 2;
    (0..ys.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(h), (i + h + 1).min(ys.len()));
            ys[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect()
}

fn seconds(task: &Task<'_>) -> Vec<f64> {
    task.grid
        .epochs
        .iter()
        .map(|&e| f64::from(e) / 10.0)
        .collect()
}

/// The bundled font (DejaVu Sans 2.37).
const SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Registers [`SANS`] as plotters' `sans-serif` (once per process).
fn register_fonts() -> Res {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, SANS).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err("the bundled font assets/fonts/DejaVuSans.ttf could not be parsed".into())
    }
}

macro_rules! render {
    ($dir:expr, $stem:expr, $size:expr, |$root:ident| $body:expr) => {{
        register_fonts()?;
        let png = $dir.join(format!("{}.png", $stem));
        {
            let $root = BitMapBackend::new(&png, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(err)?;
            $body?;
            $root.present().map_err(err)?;
        }
        let svg = $dir.join(format!("{}.svg", $stem));
        {
            let $root = SVGBackend::new(&svg, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(err)?;
            $body?;
            $root.present().map_err(err)?;
        }
        Ok::<(), String>(())
    }};
}

fn lines<'a>(
    task: &Task<'_>,
    accs: &[Acc],
    uav: Option<usize>,
    w: usize,
    xs: &'a [f64],
) -> Vec<Line<'a>> {
    task.variants
        .iter()
        .enumerate()
        .map(|(v, var)| {
            let series = accs[v].rms3d(&task.grid, uav);
            let mean = series.iter().sum::<f64>() / series.len().max(1) as f64;
            Line {
                name: format!("{} ({mean:.2} m)", label_of(&var.name)),
                color: color_of(&var.name),
                xs,
                ys: smooth(&series, w),
                width: if var.name == "dgcc-akf" { 3 } else { 2 },
            }
        })
        .collect()
}

/// Figures 6-8 of `dgcc reproduce`: `tasks` are exp1..exp4 then exp1-faults.
pub fn reproduce_figures(
    dir: &Path,
    tasks: &[Task<'_>],
    accs: &[Vec<Acc>],
    summaries: &[Vec<SummaryRow>],
) -> Res {
    // Fig. 6: pooled RMS3D(t) (1 s moving mean) for Exp. 1-4, 2 x 2 panels.
    let n4 = tasks.len().min(4);
    let lines_of =
        |t: usize, uav: Option<usize>, w: usize, xs| lines(&tasks[t], &accs[t], uav, w, xs);
    let xs: Vec<Vec<f64>> = tasks.iter().map(seconds).collect();
    render!(dir, "fig6_rms3d_exp1-4", (1600, 1100), |root| {
        let panels = root.split_evenly((2, 2));
        let mut r: Res = Ok(());
        for t in 0..n4 {
            let title = format!(
                "{}: RMS3D(t), 3 UAVs pooled (legend: mean over all epochs)",
                tasks[t].name.replace("exp", "Exp. ")
            );
            r = r.and(series_panel(
                &panels[t],
                &title,
                &lines_of(t, None, 10, &xs[t]),
                &[],
                "time (s)",
            ));
        }
        r
    })?;
    // Fig. 7: UAV3 of exp1-faults with the fault windows shaded.
    if let Some(t) = tasks.iter().position(|t| t.name == "exp1-faults") {
        let sec = |w: [u32; 2]| [f64::from(w[0]) / 10.0, f64::from(w[1]) / 10.0];
        let shade = [
            (sec(UU_FAULT_WINDOW), "U-U fault"),
            (sec(UB_FAULT_WINDOW), "U-B fault"),
            (sec(CONCURRENT_WINDOW), "concurrent"),
        ];
        render!(dir, "fig7_uav3_faults", (1600, 800), |root| {
            series_panel(
                &root,
                "exp1-faults: RMS3D(t) of UAV3 (1 s moving mean), fault windows shaded",
                &lines_of(t, Some(2), 10, &xs[t]),
                &shade,
                "time (s)",
            )
        })?;
        // Fig. 8: grouped bars of the mean per period.
        let rows = &summaries[t];
        let periods = [
            PeriodName::Normal,
            PeriodName::UuFault,
            PeriodName::UbFault,
            PeriodName::Concurrent,
        ];
        let algos: Vec<&str> = tasks[t].variants.iter().map(|v| v.name.as_str()).collect();
        render!(dir, "fig8_uav3_periods", (1600, 800), |root| {
            bars(&root, rows, &periods, &algos)
        })?;
    }
    Ok(())
}

fn bars<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[SummaryRow],
    periods: &[PeriodName],
    algos: &[&str],
) -> Res
where
    DB::ErrorType: 'static,
{
    let get = |a: &str, p: &PeriodName| {
        rows.iter()
            .find(|r| r.algo == a && r.period == *p && r.uav == Some(2))
            .map(|r| r.mean)
    };
    let y_max = periods
        .iter()
        .flat_map(|p| algos.iter().filter_map(move |a| get(a, p)))
        .fold(1.0f64, f64::max)
        * 1.15;
    let np = periods.len() as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "exp1-faults: mean RMS3D(t) of UAV3 per period",
            ("sans-serif", 22),
        )
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..np, 0.0..y_max)
        .map_err(err)?;
    let names = periods.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(periods.len() * 2 + 1)
        .x_label_formatter(&|x| {
            let i = (x - 0.5).round();
            if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].to_string()
            } else {
                String::new()
            }
        })
        .x_desc("period")
        .y_desc("mean RMS3D (m)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(err)?;
    let w = 0.8 / algos.len() as f64;
    for (ai, a) in algos.iter().enumerate() {
        let c = color_of(a);
        let rects: Vec<Rectangle<(f64, f64)>> = periods
            .iter()
            .enumerate()
            .filter_map(|(pi, p)| {
                get(a, p).map(|m| {
                    let x0 = pi as f64 + 0.1 + ai as f64 * w;
                    Rectangle::new([(x0, 0.0), (x0 + w * 0.9, m)], c.filled())
                })
            })
            .collect();
        chart
            .draw_series(rects)
            .map_err(err)?
            .label(label_of(a).to_string())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], c.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)?;
    Ok(())
}

fn sweep_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: &[SweepPoint],
    params: &[&str],
    period: &PeriodName,
    title: &str,
    xlabel: &str,
    log_x: bool,
) -> Res
where
    DB::ErrorType: 'static,
{
    let sel: Vec<&SweepPoint> = points
        .iter()
        .filter(|p| p.period == *period && params.contains(&p.param))
        .collect();
    let (xl, xh) = sel
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.value), b.max(p.value))
        });
    let (yl, yh) = sel
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.mean), b.max(p.mean))
        });
    if !xl.is_finite() {
        return Ok(());
    }
    let pad = ((yh - yl) * 0.15).max(0.05);
    let mut b = ChartBuilder::on(area);
    b.caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60);
    macro_rules! body {
        ($chart:ident) => {{
            $chart
                .configure_mesh()
                .x_desc(xlabel)
                .y_desc("mean RMS3D of UAV3 (m)")
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .draw()
                .map_err(err)?;
            for (i, param) in params.iter().enumerate() {
                let mut pts: Vec<(f64, f64)> = sel
                    .iter()
                    .filter(|p| p.param == *param)
                    .map(|p| (p.value, p.mean))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let c = COLORS[(i + 1) % COLORS.len()];
                $chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                    .map_err(err)?
                    .label(param.to_string())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                    });
                $chart
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 4, c.filled())))
                    .map_err(err)?;
            }
            $chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(err)?;
        }};
    }
    if log_x {
        let mut chart = b
            .build_cartesian_2d((xl * 0.8..xh * 1.25).log_scale(), yl - pad..yh + pad)
            .map_err(err)?;
        body!(chart);
    } else {
        let mut chart = b
            .build_cartesian_2d(xl - 0.05..xh + 0.05, yl - pad..yh + pad)
            .map_err(err)?;
        body!(chart);
    }
    Ok(())
}

/// Fig. 9 (`fig9_sensitivity`: four periods, curves alpha, gamma,
/// lambda_min, eta) and `sweep_sigma_qp` (sigma_qp, log x).
pub fn sweep_figure(dir: &Path, points: &[SweepPoint]) -> Res {
    let periods = [
        (PeriodName::Normal, "(a) Normal"),
        (PeriodName::UuFault, "(b) U-U fault"),
        (PeriodName::UbFault, "(c) U-B fault"),
        (PeriodName::Concurrent, "(d) U-U + U-B concurrent"),
    ];
    let params = ["alpha", "gamma", "lambda_min", "eta"];
    render!(dir, "fig9_sensitivity", (1400, 1000), |root| {
        let panels = root.split_evenly((2, 2));
        let mut r: Res = Ok(());
        for (i, (p, title)) in periods.iter().enumerate() {
            r = r.and(sweep_panel(
                &panels[i],
                points,
                &params,
                p,
                &format!("DGCC-AKF sensitivity, {title}"),
                "parameter value",
                false,
            ));
        }
        r
    })?;
    render!(dir, "sweep_sigma_qp", (1400, 1000), |root| {
        let panels = root.split_evenly((2, 2));
        let mut r: Res = Ok(());
        for (i, (p, title)) in periods.iter().enumerate() {
            r = r.and(sweep_panel(
                &panels[i],
                points,
                &["sigma_qp"],
                p,
                &format!("process noise sigma_qp, {title}"),
                "sigma_qp per epoch (m), log scale",
                true,
            ));
        }
        r
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Draws Fig. 9 from synthetic points with the bundled font: text
    /// rendering fails (an error, not a blank figure) when no font is
    /// registered, so this proves that figures need no system font. `.ci/run`
    /// runs it with fontconfig out of reach.
    #[test]
    fn draws_a_figure_with_the_bundled_font() {
        let dir = std::env::temp_dir().join(format!("dgcc-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut points = Vec::new();
        for param in ["alpha", "gamma", "lambda_min", "eta", "sigma_qp"] {
            for (i, value) in [0.1, 0.4, 0.7].into_iter().enumerate() {
                for period in ["normal", "uu-fault", "ub-fault", "concurrent"] {
                    points.push(SweepPoint {
                        param,
                        value,
                        period: period.into(),
                        mean: 2.0 + i as f64 * 0.1,
                        floor_uu: Some(0.1),
                        floor_ub: Some(0.2),
                        lambda_uu: Some(0.8),
                        lambda_ub: Some(0.9),
                    });
                }
            }
        }
        sweep_figure(&dir, &points).unwrap();
        let png = std::fs::read(dir.join("fig9_sensitivity.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(dir.join("fig9_sensitivity.svg")).unwrap();
        assert!(
            svg.contains("(a) Normal"),
            "the SVG carries the panel titles"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
