//! The least-squares start of docs/algorithm.md §9, for datasets without `init.csv`.
//!
//! 1. **Single-epoch fix** of UAV `i` at an epoch where it has ranges to at
//!    least [`InitOptions::min_stations`] stations: Gauss-Newton on the
//!    single-difference residuals
//!    `r_b = (rho_ref - rho_b) - (|p - p_ref| - |p - p_b|)`, `b != ref`, with
//!    Jacobian rows `(p - p_ref)/|p - p_ref| - (p - p_b)/|p - p_b|` (unweighted
//!    normal equations, Cholesky). Reference (§3): the designated reference
//!    station when it has a range, else the station seen at the highest
//!    elevation `atan2(du, hypot(de, dn))` of `p - p_b` (ties: lowest id)
//!    from the current estimate: chosen at the start point, re-chosen at the
//!    converged point, and, if it changed, the iteration is run again from
//!    there with the new reference (once).
//!
//!    **Start point** \[choice\] "above the network": the centroid (E, N) of the
//!    stations used in the fix, at their mean height plus
//!    [`InitOptions::start_height_m`] (4000 m). Starting above the stations
//!    keeps the iteration away from the mirror solution below the (nearly
//!    coplanar) station plane.
//!
//!    **Mirror** \[choice\]: the stations being nearly coplanar, the reflection
//!    of the solution through their plane is an almost exact local minimum.
//!    A converged point more than 100 m below the lowest station is taken for
//!    it: the iteration is run again from its reflection about the stations'
//!    mean height, and the fix is rejected if it ends below again.
//!
//!    Converged when a step is shorter than [`InitOptions::step_tol_m`]
//!    (1e-4 m) within [`InitOptions::max_iterations`] (20). A fix is rejected
//!    when it does not converge, the normal matrix is singular, or the RMS of
//!    its final residuals exceeds [`InitOptions::max_rms_m`] (30 m: with the
//!    2 m per-link noise of §9 the single differences have about 2.8 m).
//! 2. **Straight-line fit** per UAV: `p(t) = p_m + v (t - t_m)` by linear
//!    least squares over its first [`InitOptions::fixes`] (10) epochs having
//!    a fix (`t_m` their mean time, `p_m` their mean fix).
//! 3. **Start**: the first epoch by which every UAV has its fit (the latest of
//!    the UAVs' last fix epochs); every fit is extrapolated to that epoch's
//!    `t_s`.

use nalgebra::{Matrix3, Vector3};

use super::error::DatasetError;
use super::model::{Dataset, Kinematic, UbRow};

/// Tuning of [`least_squares_init_with`]; [`Default`] is the spec's setting.
#[derive(Clone, Debug, PartialEq)]
pub struct InitOptions {
    /// Fixes per UAV in the straight-line fit (default 10; at least 1, with 1
    /// the velocity is zero).
    pub fixes: usize,
    /// Fewest stations with a range at an epoch for a fix (default 4, at least 4).
    pub min_stations: usize,
    /// Height of the Gauss-Newton start above the mean height of the stations
    /// used, metres (default 4000).
    pub start_height_m: f64,
    /// Most Gauss-Newton iterations per fix (default 20).
    pub max_iterations: usize,
    /// Convergence: step length below this, metres (default 1e-4).
    pub step_tol_m: f64,
    /// Largest accepted RMS of a fix's single-difference residuals, metres (default 30).
    pub max_rms_m: f64,
}

impl Default for InitOptions {
    fn default() -> Self {
        InitOptions {
            fixes: 10,
            min_stations: 4,
            start_height_m: 4000.0,
            max_iterations: 20,
            step_tol_m: 1e-4,
            max_rms_m: 30.0,
        }
    }
}

/// The least-squares start: the epoch the filters start at and every UAV's
/// state there.
#[derive(Clone, Debug, PartialEq)]
pub struct InitFix {
    /// The start epoch (the first epoch by which every UAV has its fit).
    pub epoch: u32,
    /// Its time, seconds.
    pub t_s: f64,
    /// One state per UAV, indexed by UAV id: ENU position (m) and velocity
    /// (m/s) at `t_s`.
    pub states: Vec<Kinematic>,
}

/// Why no least-squares start exists.
#[derive(Debug, thiserror::Error)]
pub enum InitError {
    /// The dataset breaks a docs/formats.md rule.
    #[error("cannot start from an invalid dataset: {0}")]
    Dataset(#[from] DatasetError),
    /// The options are unusable.
    #[error("invalid least-squares start options: {0}")]
    Options(String),
    /// Some UAV has too few epochs with an accepted single-epoch fix.
    #[error(
        "UAV {uav}: no least-squares start: expected single-epoch fixes at {needed} epochs, found {found} \
         ({candidates} epochs have ranges to at least {min_stations} stations; rejected fixes: \
         {no_convergence} did not converge, {singular} had a singular geometry, {high_rms} had a residual RMS above {max_rms_m} m, \
         {below_stations} stayed below the stations)"
    )]
    TooFewFixes {
        uav: usize,
        needed: usize,
        found: usize,
        min_stations: usize,
        candidates: usize,
        no_convergence: usize,
        singular: usize,
        high_rms: usize,
        below_stations: usize,
        max_rms_m: f64,
    },
}

/// [`least_squares_init_with`] with the default options (10 fixes, at least 4 stations).
pub fn least_squares_init(ds: &Dataset) -> Result<InitFix, InitError> {
    least_squares_init_with(ds, &InitOptions::default())
}

/// Why one single-epoch fix failed.
#[derive(Clone, Copy, Debug, PartialEq)]
enum FixFailure {
    NoConvergence,
    Singular,
    HighRms,
    BelowStations,
}

/// One station's range at an epoch.
#[derive(Clone, Copy, Debug)]
struct Obs {
    id: usize,
    pos: Vector3<f64>,
    range: f64,
}

/// The least-squares start of docs/algorithm.md §9 (see the module docs).
pub fn least_squares_init_with(ds: &Dataset, opts: &InitOptions) -> Result<InitFix, InitError> {
    ds.validate()?;
    if opts.fixes == 0 || opts.min_stations < 4 || opts.max_iterations == 0 {
        return Err(InitError::Options(format!(
            "expected fixes >= 1, min_stations >= 4 and max_iterations >= 1, found {}, {}, {}",
            opts.fixes, opts.min_stations, opts.max_iterations
        )));
    }
    if !(opts.step_tol_m > 0.0 && opts.max_rms_m > 0.0 && opts.start_height_m.is_finite()) {
        return Err(InitError::Options(format!(
            "expected positive step_tol_m and max_rms_m and a finite start_height_m, found {}, {}, {}",
            opts.step_tol_m, opts.max_rms_m, opts.start_height_m
        )));
    }
    let uavs = ds.meta.uavs;
    let station_pos = |id: usize| {
        ds.site
            .stations
            .binary_search_by_key(&id, |s| s.id)
            .ok()
            .map(|k| Vector3::from(ds.site.stations[k].enu))
    };

    // (epoch, t_s, fix) per UAV, and failure counts.
    let mut fixes: Vec<Vec<(u32, f64, Vector3<f64>)>> = vec![Vec::new(); uavs];
    let mut candidates = vec![0usize; uavs];
    let mut failures = vec![[0usize; 4]; uavs];
    let mut complete = 0;
    // ub is sorted by (epoch, uav, station): one chunk per (epoch, uav).
    for chunk in ds
        .ub
        .chunk_by(|a: &UbRow, b: &UbRow| a.epoch == b.epoch && a.uav == b.uav)
    {
        let first = chunk[0];
        let uav = first.uav;
        if fixes[uav].len() >= opts.fixes || chunk.len() < opts.min_stations {
            continue;
        }
        let obs: Vec<Obs> = chunk
            .iter()
            .filter_map(|r| {
                station_pos(r.station).map(|pos| Obs {
                    id: r.station,
                    pos,
                    range: r.range_m,
                })
            })
            .collect();
        candidates[uav] += 1;
        match single_epoch_fix(&obs, ds.site.reference, opts) {
            Ok(p) => {
                fixes[uav].push((first.epoch, first.t_s, p));
                if fixes[uav].len() == opts.fixes {
                    complete += 1;
                    if complete == uavs {
                        break;
                    }
                }
            }
            Err(f) => failures[uav][f as usize] += 1,
        }
    }

    if let Some(uav) = (0..uavs).find(|&u| fixes[u].len() < opts.fixes) {
        return Err(InitError::TooFewFixes {
            uav,
            needed: opts.fixes,
            found: fixes[uav].len(),
            min_stations: opts.min_stations,
            candidates: candidates[uav],
            no_convergence: failures[uav][FixFailure::NoConvergence as usize],
            singular: failures[uav][FixFailure::Singular as usize],
            high_rms: failures[uav][FixFailure::HighRms as usize],
            below_stations: failures[uav][FixFailure::BelowStations as usize],
            max_rms_m: opts.max_rms_m,
        });
    }

    // Start: the latest last-fix epoch over the UAVs.
    let (epoch, t_s) = fixes
        .iter()
        .filter_map(|f| f.last().map(|&(e, t, _)| (e, t)))
        .max_by_key(|&(e, _)| e)
        .ok_or_else(|| InitError::Options("the dataset has no UAVs".into()))?;

    let states = fixes
        .iter()
        .map(|f| {
            let (pm, v, tm) = line_fit(f);
            let p = pm + v * (t_s - tm);
            Kinematic {
                pos: p.into(),
                vel: v.into(),
            }
        })
        .collect();
    Ok(InitFix { epoch, t_s, states })
}

/// Straight-line least squares `p(t) = p_m + v (t - t_m)`: returns `(p_m, v, t_m)`.
fn line_fit(f: &[(u32, f64, Vector3<f64>)]) -> (Vector3<f64>, Vector3<f64>, f64) {
    let n = f.len() as f64;
    let tm = f.iter().map(|x| x.1).sum::<f64>() / n;
    let pm = f.iter().map(|x| x.2).sum::<Vector3<f64>>() / n;
    let stt: f64 = f.iter().map(|x| (x.1 - tm).powi(2)).sum();
    let v = if stt > 0.0 {
        f.iter()
            .map(|x| (x.2 - pm) * (x.1 - tm))
            .sum::<Vector3<f64>>()
            / stt
    } else {
        Vector3::zeros()
    };
    (pm, v, tm)
}

/// The reference station index in `obs` seen from `p` (§3 rule).
fn choose_reference(obs: &[Obs], designated: usize, p: &Vector3<f64>) -> usize {
    if let Some(k) = obs.iter().position(|o| o.id == designated) {
        return k;
    }
    let mut best = 0;
    let mut best_el = f64::NEG_INFINITY;
    for (k, o) in obs.iter().enumerate() {
        let d = p - o.pos;
        let el = d.z.atan2(d.x.hypot(d.y));
        // Strictly greater, visiting ascending ids: ties keep the lowest id.
        if el > best_el || (el == best_el && o.id < obs[best].id) {
            best = k;
            best_el = el;
        }
    }
    best
}

/// Single-difference residuals and Jacobian at `p` for reference `r`;
/// `None` when `p` is (nearly) at a station.
fn residuals(obs: &[Obs], r: usize, p: &Vector3<f64>) -> Option<(Vec<f64>, Vec<Vector3<f64>>)> {
    let dr = p - obs[r].pos;
    let nr = dr.norm();
    if nr < 1e-3 {
        return None;
    }
    let mut res = Vec::with_capacity(obs.len() - 1);
    let mut jac = Vec::with_capacity(obs.len() - 1);
    for (k, o) in obs.iter().enumerate() {
        if k == r {
            continue;
        }
        let db = p - o.pos;
        let nb = db.norm();
        if nb < 1e-3 {
            return None;
        }
        res.push((obs[r].range - o.range) - (nr - nb));
        jac.push(dr / nr - db / nb);
    }
    Some((res, jac))
}

/// Gauss-Newton from `p` with reference `r`: the converged point.
fn gauss_newton(
    obs: &[Obs],
    r: usize,
    mut p: Vector3<f64>,
    opts: &InitOptions,
) -> Result<Vector3<f64>, FixFailure> {
    for _ in 0..opts.max_iterations {
        let (res, jac) = residuals(obs, r, &p).ok_or(FixFailure::Singular)?;
        let mut n = Matrix3::zeros();
        let mut g = Vector3::zeros();
        for (h, z) in jac.iter().zip(&res) {
            n += h * h.transpose();
            g += h * *z;
        }
        let dx = n.cholesky().ok_or(FixFailure::Singular)?.solve(&g);
        p += dx;
        if !p.iter().all(|x| x.is_finite()) {
            return Err(FixFailure::NoConvergence);
        }
        if dx.norm() < opts.step_tol_m {
            return Ok(p);
        }
    }
    Err(FixFailure::NoConvergence)
}

/// How far below the lowest station a fix is taken for the mirror solution, metres.
const MIRROR_MARGIN_M: f64 = 100.0;

/// A single-epoch fix (module docs, step 1).
fn single_epoch_fix(
    obs: &[Obs],
    designated: usize,
    opts: &InitOptions,
) -> Result<Vector3<f64>, FixFailure> {
    if obs.len() < 4 {
        return Err(FixFailure::Singular);
    }
    let n = obs.len() as f64;
    let centroid = obs.iter().map(|o| o.pos).sum::<Vector3<f64>>() / n;
    let start = Vector3::new(centroid.x, centroid.y, centroid.z + opts.start_height_m);
    let mut r = choose_reference(obs, designated, &start);
    let mut p = gauss_newton(obs, r, start, opts)?;
    let again = choose_reference(obs, designated, &p);
    if again != r {
        r = again;
        p = gauss_newton(obs, r, p, opts)?;
    }
    // The stations are nearly coplanar: the mirror image of the solution
    // through their plane is an almost exact local minimum. A fix far below
    // the lowest station is taken for it and iterated again from its
    // reflection about the stations' mean height.
    let lowest = obs.iter().map(|o| o.pos.z).fold(f64::INFINITY, f64::min);
    if p.z < lowest - MIRROR_MARGIN_M {
        let reflected = Vector3::new(p.x, p.y, 2.0 * centroid.z - p.z);
        r = choose_reference(obs, designated, &reflected);
        p = gauss_newton(obs, r, reflected, opts)?;
        if p.z < lowest - MIRROR_MARGIN_M {
            return Err(FixFailure::BelowStations);
        }
    }
    let (res, _) = residuals(obs, r, &p).ok_or(FixFailure::Singular)?;
    let rms = (res.iter().map(|x| x * x).sum::<f64>() / res.len() as f64).sqrt();
    if rms > opts.max_rms_m {
        return Err(FixFailure::HighRms);
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{Meta, Site, Station};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// The site table of docs/algorithm.md §9.
    const SITE: [[f64; 3]; 6] = dgcc_core::SPEC_SITE_ENU;

    /// Three straight lines at 4500 m and 90 m/s, 10 Hz.
    fn truth(uav: usize, t: f64) -> Kinematic {
        let (start, heading_deg): ([f64; 3], f64) = match uav {
            0 => ([30_000.0, 5_000.0, 4500.0], 200.0),
            1 => ([-25_000.0, 20_000.0, 4520.0], 120.0),
            _ => ([5_000.0, -30_000.0, 4480.0], 10.0),
        };
        let h = heading_deg.to_radians();
        let vel = [90.0 * h.sin(), 90.0 * h.cos(), 0.0];
        Kinematic {
            pos: [0, 1, 2].map(|i| start[i] + vel[i] * t),
            vel,
        }
    }

    /// `keep(epoch, uav, station)` says which ranges exist; `sigma` the noise.
    fn dataset(
        epochs: u32,
        sigma: f64,
        seed: u64,
        keep: impl Fn(u32, usize, usize) -> bool,
    ) -> Dataset {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma.max(1e-300)).expect("valid std");
        let mut ub = Vec::new();
        for epoch in 0..epochs {
            let t_s = f64::from(epoch) / 10.0;
            for uav in 0..3 {
                let p = truth(uav, t_s).pos;
                for (station, s) in SITE.iter().enumerate() {
                    if !keep(epoch, uav, station) {
                        continue;
                    }
                    let d = ((p[0] - s[0]).powi(2) + (p[1] - s[1]).powi(2) + (p[2] - s[2]).powi(2))
                        .sqrt();
                    let e = if sigma > 0.0 {
                        noise.sample(&mut rng)
                    } else {
                        0.0
                    };
                    ub.push(UbRow {
                        t_meas_s: None,
                        epoch,
                        t_s,
                        uav,
                        station,
                        range_m: d + e,
                    });
                }
            }
        }
        Dataset {
            alt: None,
            meta: Meta {
                format_version: 1,
                name: "init-test".into(),
                rate_hz: 10.0,
                uavs: 3,
                frame: "local ENU".into(),
                replay: false,
                periods: vec![],
                faults: vec![],
            },
            site: Site {
                stations: SITE
                    .iter()
                    .enumerate()
                    .map(|(id, &enu)| Station { id, enu })
                    .collect(),
                reference: 0,
                geodetic_origin: None,
            },
            ub,
            uu: vec![],
            init: None,
            truth: None,
        }
    }

    fn errors(fix: &InitFix) -> Vec<(f64, f64)> {
        fix.states
            .iter()
            .enumerate()
            .map(|(uav, k)| {
                let t = truth(uav, fix.t_s);
                let dp = (0..3)
                    .map(|i| (k.pos[i] - t.pos[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let dv = (0..3)
                    .map(|i| (k.vel[i] - t.vel[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                (dp, dv)
            })
            .collect()
    }

    #[test]
    fn exact_ranges_recover_the_trajectories() {
        let ds = dataset(30, 0.0, 1, |_, _, _| true);
        let fix = least_squares_init(&ds).expect("init");
        assert_eq!(fix.epoch, 9);
        assert!((fix.t_s - 0.9).abs() < 1e-12);
        assert_eq!(fix.states.len(), 3);
        for (uav, (dp, dv)) in errors(&fix).into_iter().enumerate() {
            assert!(dp < 0.01, "uav {uav}: position error {dp} m");
            assert!(dv < 0.01, "uav {uav}: velocity error {dv} m/s");
        }
    }

    #[test]
    fn start_waits_for_the_last_uav_and_extrapolates() {
        // UAV 1 sees only 3 stations in epochs 0..5, and BS0 (the designated
        // reference) is lost for UAV 2 throughout: the elevation rule picks its
        // reference. UAV 1's 10th fix is at epoch 14.
        let ds = dataset(40, 0.0, 2, |e, u, b| {
            !(u == 1 && e < 5 && b >= 3 || u == 2 && b == 0)
        });
        let fix = least_squares_init(&ds).expect("init");
        assert_eq!(fix.epoch, 14);
        assert!((fix.t_s - 1.4).abs() < 1e-12);
        for (uav, (dp, dv)) in errors(&fix).into_iter().enumerate() {
            assert!(dp < 0.01, "uav {uav}: position error {dp} m");
            assert!(dv < 0.01, "uav {uav}: velocity error {dv} m/s");
        }
    }

    #[test]
    fn elevation_reference_rule() {
        let obs: Vec<Obs> = SITE
            .iter()
            .enumerate()
            .skip(1)
            .map(|(id, &p)| Obs {
                id,
                pos: Vector3::from(p),
                range: 1.0,
            })
            .collect();
        // Right above BS1: it has the highest elevation.
        let k = choose_reference(&obs, 0, &Vector3::new(8000.0, 6000.0, 4000.0));
        assert_eq!(obs[k].id, 1);
        // Above BS4.
        let k = choose_reference(&obs, 0, &Vector3::new(8000.0, -18000.0, 4000.0));
        assert_eq!(obs[k].id, 4);
        // Designated reference present: always chosen.
        let k = choose_reference(&obs, 3, &Vector3::new(8000.0, 6000.0, 4000.0));
        assert_eq!(obs[k].id, 3);
    }

    /// Predicted covariance of the start (position, velocity) of `uav` from the
    /// geometry: per fix `(H^T H)^-1 H^T C H (H^T H)^-1` with the single
    /// differences' covariance `C = sigma^2 (I + 1 1^T)`, propagated through
    /// the line fit evaluated at the last fix (epochs 0..10 at 10 Hz).
    fn predicted_cov(uav: usize, sigma: f64) -> (Matrix3<f64>, Matrix3<f64>) {
        let times: Vec<f64> = (0..10).map(|k| f64::from(k) / 10.0).collect();
        let tm = times.iter().sum::<f64>() / 10.0;
        let stt: f64 = times.iter().map(|t| (t - tm).powi(2)).sum();
        let (mut cp, mut cv) = (Matrix3::zeros(), Matrix3::zeros());
        for &t in &times {
            let p = Vector3::from(truth(uav, t).pos);
            let u: Vec<Vector3<f64>> = SITE
                .iter()
                .map(|s| (p - Vector3::from(*s)).normalize())
                .collect();
            let h = nalgebra::DMatrix::from_fn(5, 3, |r, c| u[0][c] - u[r + 1][c]);
            let cmat = nalgebra::DMatrix::from_fn(5, 5, |r, c| if r == c { 2.0 } else { 1.0 })
                * sigma
                * sigma;
            let n_inv = (h.transpose() * &h).try_inverse().expect("observable");
            let g = &n_inv * h.transpose();
            let cf = &g * cmat * g.transpose();
            let cf = Matrix3::from_fn(|r, c| cf[(r, c)]);
            let wp = 0.1 + (0.9 - tm) * (t - tm) / stt;
            let wv = (t - tm) / stt;
            cp += cf * wp * wp;
            cv += cf * wv * wv;
        }
        (cp, cv)
    }

    #[test]
    fn noisy_ranges_match_the_geometry() {
        // 2 m per-link noise (§9), 20 seeds x 3 UAVs. The errors must be those
        // the geometry predicts: mean normalised squared error near 3 (the
        // chi-square mean for 3 axes) and no axis beyond 4.5 std. (Over the
        // 0.9 s of 10 fixes at 10 Hz the predicted std reach 15 m vertical
        // position and 28 m/s vertical velocity for UAV 0, and 7-17 m/s
        // horizontal velocity for UAV 1 outside the network.)
        let sigma = 2.0;
        let runs = 20;
        let (mut nees_p, mut nees_v) = (0.0, 0.0);
        let mut worst_z: f64 = 0.0;
        let covs: Vec<_> = (0..3).map(|u| predicted_cov(u, sigma)).collect();
        for seed in 0..runs {
            let ds = dataset(30, sigma, 100 + seed, |_, _, _| true);
            let fix = least_squares_init(&ds).expect("init");
            assert_eq!(fix.epoch, 9);
            for (uav, k) in fix.states.iter().enumerate() {
                let t = truth(uav, fix.t_s);
                let ep = Vector3::from(k.pos) - Vector3::from(t.pos);
                let ev = Vector3::from(k.vel) - Vector3::from(t.vel);
                let (cp, cv) = covs[uav];
                nees_p += (ep.transpose() * cp.try_inverse().expect("pd") * ep)[0];
                nees_v += (ev.transpose() * cv.try_inverse().expect("pd") * ev)[0];
                // Every axis within 4.5 predicted standard deviations.
                for i in 0..3 {
                    worst_z = worst_z.max(ep[i].abs() / cp[(i, i)].sqrt());
                    worst_z = worst_z.max(ev[i].abs() / cv[(i, i)].sqrt());
                }
            }
        }
        let n = f64::from(3 * runs as u32);
        let (nees_p, nees_v) = (nees_p / n, nees_v / n);
        for (uav, (cp, cv)) in covs.iter().enumerate() {
            eprintln!(
                "uav {uav}: predicted std E,N,U position {:.2} {:.2} {:.2} m, velocity {:.2} {:.2} {:.2} m/s",
                cp[(0, 0)].sqrt(),
                cp[(1, 1)].sqrt(),
                cp[(2, 2)].sqrt(),
                cv[(0, 0)].sqrt(),
                cv[(1, 1)].sqrt(),
                cv[(2, 2)].sqrt()
            );
        }
        eprintln!(
            "noisy init: NEES position {nees_p:.2}, velocity {nees_v:.2}; worst normalised axis error {worst_z:.2}"
        );
        assert!((1.5..5.0).contains(&nees_p), "position NEES {nees_p}");
        assert!((1.5..5.0).contains(&nees_v), "velocity NEES {nees_v}");
        assert!(worst_z < 4.5, "an axis error of {worst_z} predicted std");
        // The geometry itself: UAV 2 (south, inside the network's spread) is
        // metre-level; UAV 1 (north-west, outside it) is not.
        let (cp2, _) = covs[2];
        assert!(
            cp2.trace().sqrt() < 8.0,
            "UAV 2 predicted 3D std {}",
            cp2.trace().sqrt()
        );
    }

    #[test]
    fn too_few_stations_is_a_clear_error() {
        // UAV 2 never has more than 3 stations.
        let ds = dataset(30, 0.0, 3, |_, u, b| u != 2 || b < 3);
        match least_squares_init(&ds) {
            Err(InitError::TooFewFixes {
                uav,
                needed,
                found,
                candidates,
                ..
            }) => {
                assert_eq!((uav, needed, found, candidates), (2, 10, 0, 0));
            }
            other => panic!("expected TooFewFixes, got {other:?}"),
        }
        let msg = least_squares_init(&ds).unwrap_err().to_string();
        assert!(msg.starts_with("UAV 2: no least-squares start"), "{msg}");
    }

    #[test]
    fn short_dataset_and_bad_ranges_reject() {
        // Only 5 epochs: fewer than 10 fixes.
        let ds = dataset(5, 0.0, 4, |_, _, _| true);
        match least_squares_init(&ds) {
            Err(InitError::TooFewFixes { uav, found, .. }) => assert_eq!((uav, found), (0, 5)),
            other => panic!("expected TooFewFixes, got {other:?}"),
        }
        // Ranges corrupted by 500 m on one station for UAV 0: residual RMS too high.
        let mut ds = dataset(30, 0.0, 5, |_, _, _| true);
        for r in ds.ub.iter_mut().filter(|r| r.uav == 0 && r.station == 5) {
            r.range_m += 500.0;
        }
        match least_squares_init(&ds) {
            Err(InitError::TooFewFixes { uav, high_rms, .. }) => {
                assert_eq!(uav, 0);
                assert_eq!(high_rms, 30);
            }
            other => panic!("expected TooFewFixes, got {other:?}"),
        }
        // An invalid dataset is refused.
        let mut ds = dataset(12, 0.0, 6, |_, _, _| true);
        ds.ub[3].range_m = -1.0;
        assert!(matches!(
            least_squares_init(&ds),
            Err(InitError::Dataset(_))
        ));
    }
}
