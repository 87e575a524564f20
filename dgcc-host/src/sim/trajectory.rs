//! Fixed-wing routes of spec §9: three UAVs at 85-95 m/s, about 4500 m,
//! 10 Hz, entering from the periphery inward, then a search pattern of
//! coordinated turns.
//!
//! # Kinematic model
//!
//! Each UAV `i` flies a heading `psi_i(t)` (radians, clockwise from north) at
//! a horizontal speed `s_i(t)`; its horizontal velocity is
//! `s_i(t) (sin psi_i, cos psi_i)` (east, north). The heading follows a
//! schedule of turns common to the formation, UAV `i` starting each turn
//! `turn_delay_s[i]` later than the schedule. A turn has a raised-cosine
//! turn-rate ramp (roll-in and roll-out over `ramp_s`), so heading rate and
//! horizontal acceleration are continuous; its peak rate is
//! `g tan(bank_peak) / speed_mean`, so the bank of the coordinated turn,
//! `atan(s omega / g)`, stays within `bank_peak` scaled by the speed ratio
//! (below 30 deg for the presets). Speed and altitude vary gently
//! (sinusoids; a few m/s, a few tens of metres). Heading, speed and vertical
//! motion are analytic; east/north positions are integrated from the exact
//! velocity with Simpson's rule on substeps of 20 ms, so the velocity in
//! every [`TruthRow`] is the derivative of its position to well below
//! 1 mm/s.
//!
//! The search pattern is a lawnmower of legs along the first search heading
//! and its reciprocal, joined by 180 deg turns that step sideways by one turn
//! diameter; after `strips` turns the sweep reverses direction, so the
//! pattern stays over the site for any epoch count.
//!
//! Trajectories do not depend on any Monte Carlo seed; the replay preset
//! adds a fixed-seed wobble ([`Wobble`]).

use std::f64::consts::PI;

use crate::dataset::{Kinematic, TruthRow};

use super::SimError;
use super::rng::{Domain, Draws, Stream};

/// Number of UAVs of the paper's scenarios.
pub const UAVS: usize = 3;
/// Epoch rate in Hz (spec §9).
pub const RATE_HZ: f64 = 10.0;
/// Default epoch count: the spec's 4000 plus a margin.
pub const DEFAULT_EPOCHS: u32 = 4200;
/// Largest epoch count the generators accept.
pub const MAX_EPOCHS: u32 = 1_000_000;
/// Standard gravity, m/s^2.
pub const G: f64 = 9.80665;

/// Substeps per epoch for the position quadrature.
const SUBSTEPS: usize = 5;

/// A band-limited random perturbation of heading and speed, the stand-in for
/// the small irregularities of a recorded flight: per UAV a sum of
/// sinusoids with random periods and phases drawn from a fixed seed. Its
/// amplitudes are bounded: `|dpsi| <= heading_amp_rad`, `|ds| <= speed_amp_mps`.
#[derive(Clone, Debug, PartialEq)]
pub struct Wobble {
    /// Per UAV: (amplitude rad, angular frequency rad/s, phase rad).
    pub heading: [Vec<[f64; 3]>; UAVS],
    /// Per UAV: (amplitude m/s, angular frequency rad/s, phase rad).
    pub speed: [Vec<[f64; 3]>; UAVS],
}

impl Wobble {
    /// Components with periods in `[30, 120]` s, total heading amplitude
    /// `heading_amp_deg` and total speed amplitude `speed_amp_mps`, drawn
    /// from `seed` (a recording key, not a Monte Carlo run).
    pub fn from_seed(seed: u64, heading_amp_deg: f64, speed_amp_mps: f64) -> Self {
        const COMPONENTS: usize = 5;
        let mut d = Draws::new(Domain::Recording, seed, 0, Stream::Wobble);
        let mut link = 0usize;
        let mut comps = |total: f64, uav: usize| {
            let mut raw = Vec::with_capacity(COMPONENTS);
            for _ in 0..COMPONENTS {
                let w = 0.5 + d.uniform(0, uav, link);
                let period = 30.0 + 90.0 * d.uniform(0, uav, link + 1);
                let phase = 2.0 * PI * d.uniform(0, uav, link + 2);
                link += 3;
                raw.push([w, 2.0 * PI / period, phase]);
            }
            let sum: f64 = raw.iter().map(|c| c[0]).sum();
            for c in &mut raw {
                c[0] *= total / sum;
            }
            raw
        };
        let heading = std::array::from_fn(|i| comps(heading_amp_deg.to_radians(), i));
        let speed = std::array::from_fn(|i| comps(speed_amp_mps, i));
        Self { heading, speed }
    }

    fn eval(comps: &[[f64; 3]], t: f64) -> f64 {
        comps.iter().map(|c| c[0] * (c[1] * t + c[2]).sin()).sum()
    }
}

/// The parameters of a three-UAV route (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct RoutePlan {
    /// Entry position of each UAV (east, north, mean altitude), metres.
    pub entry: [[f64; 3]; UAVS],
    /// Initial (inbound) heading, degrees clockwise from north.
    pub heading0_deg: f64,
    /// Duration of the straight inbound leg, seconds.
    pub inbound_s: f64,
    /// Signed heading change of the turn onto the first search leg, degrees
    /// (positive: right turn).
    pub first_turn_deg: f64,
    /// Duration of each straight search leg, seconds.
    pub leg_s: f64,
    /// Direction of the first 180 deg turn: +1 right, -1 left.
    pub first_sweep_sign: f64,
    /// 180 deg turns per sweep before the lawnmower reverses (>= 1).
    pub strips: u32,
    /// Peak bank angle of a turn at `speed_mean`, degrees.
    pub bank_peak_deg: f64,
    /// Roll-in and roll-out duration of a turn, seconds.
    pub ramp_s: f64,
    /// Per UAV delay of every turn, seconds (varies the formation geometry).
    pub turn_delay_s: [f64; UAVS],
    /// Mean horizontal speed, m/s.
    pub speed_mean: f64,
    /// Speed variation amplitude, m/s.
    pub speed_amp: f64,
    /// Per UAV period of the speed variation, seconds.
    pub speed_period_s: [f64; UAVS],
    /// Per UAV phase of the speed variation, radians.
    pub speed_phase: [f64; UAVS],
    /// Per UAV altitude variation amplitude, metres.
    pub alt_amp: [f64; UAVS],
    /// Per UAV period of the altitude variation, seconds.
    pub alt_period_s: [f64; UAVS],
    /// Per UAV phase of the altitude variation, radians.
    pub alt_phase: [f64; UAVS],
    /// Optional recorded-style wobble.
    pub wobble: Option<Wobble>,
}

impl RoutePlan {
    /// The route of the simulated scenarios (Exp. 1-4): entry 32-35 km ENE of
    /// BS0 heading south-west, 90 s inbound, then north-south search legs of
    /// 40 s stepping west, peak bank 27 deg.
    pub fn paper() -> Self {
        Self {
            entry: [
                [30_500.0, 9_000.0, 4_500.0],
                [32_500.0, 11_500.0, 4_560.0],
                [33_100.0, 6_600.0, 4_440.0],
            ],
            heading0_deg: 230.0,
            inbound_s: 90.0,
            first_turn_deg: -50.0,
            leg_s: 40.0,
            first_sweep_sign: 1.0,
            strips: 5,
            bank_peak_deg: 27.0,
            ramp_s: 5.0,
            turn_delay_s: [0.0, 3.0, 6.0],
            speed_mean: 90.0,
            speed_amp: 3.0,
            speed_period_s: [140.0, 170.0, 110.0],
            speed_phase: [0.0, 2.0, 4.0],
            alt_amp: [25.0, 30.0, 20.0],
            alt_period_s: [100.0, 130.0, 85.0],
            alt_phase: [0.0, 1.5, 3.0],
            wobble: None,
        }
    }

    /// The "recorded-style" route of the semi-physical replay: entry 41-45 km
    /// east of BS0, beyond most stations' coverage, 330 s straight inbound
    /// towards the middle of the site, then the search pattern; peak bank
    /// 25 deg plus a fixed-seed wobble of at most 1.5 deg heading and
    /// 1.5 m/s speed.
    pub fn replay(wobble_seed: u64) -> Self {
        Self {
            entry: [
                [42_500.0, 5_000.0, 4_500.0],
                [41_000.0, 7_800.0, 4_550.0],
                [44_300.0, 2_700.0, 4_450.0],
            ],
            heading0_deg: 261.5,
            inbound_s: 330.0,
            first_turn_deg: -81.5,
            leg_s: 50.0,
            first_sweep_sign: 1.0,
            strips: 5,
            bank_peak_deg: 25.0,
            ramp_s: 5.0,
            turn_delay_s: [0.0, 3.0, 6.0],
            speed_mean: 90.0,
            speed_amp: 3.0,
            speed_period_s: [150.0, 115.0, 175.0],
            speed_phase: [1.0, 3.0, 5.0],
            alt_amp: [30.0, 20.0, 25.0],
            alt_period_s: [120.0, 90.0, 105.0],
            alt_phase: [0.5, 2.5, 4.5],
            wobble: Some(Wobble::from_seed(wobble_seed, 1.5, 1.5)),
        }
    }

    fn check(&self) -> Result<(), SimError> {
        let finite = self.entry.iter().flatten().all(|v| v.is_finite())
            && [
                self.heading0_deg,
                self.inbound_s,
                self.first_turn_deg,
                self.leg_s,
                self.first_sweep_sign,
                self.bank_peak_deg,
                self.ramp_s,
                self.speed_mean,
                self.speed_amp,
            ]
            .iter()
            .all(|v| v.is_finite());
        let ok = finite
            && self.inbound_s >= 0.0
            && self.leg_s >= 0.0
            && self.strips >= 1
            && self.bank_peak_deg > 0.0
            && self.bank_peak_deg < 60.0
            && self.ramp_s > 0.0
            && self.speed_mean > 0.0
            && self.speed_amp >= 0.0
            && self.speed_amp < self.speed_mean
            && self.turn_delay_s.iter().all(|d| d.is_finite() && *d >= 0.0)
            && self
                .speed_period_s
                .iter()
                .all(|p| p.is_finite() && *p > 0.0)
            && self.alt_period_s.iter().all(|p| p.is_finite() && *p > 0.0);
        if ok {
            Ok(())
        } else {
            Err(SimError::BadParameter("route plan".into()))
        }
    }
}

/// One scheduled turn with a raised-cosine turn-rate profile.
#[derive(Clone, Copy, Debug)]
struct Turn {
    start: f64,
    /// Signed peak turn rate, rad/s.
    rate: f64,
    ramp: f64,
    hold: f64,
}

impl Turn {
    fn new(start: f64, delta: f64, peak_rate: f64, ramp: f64) -> Self {
        // Total heading change = rate * (ramp + hold).
        let (rate, hold) = if delta.abs() >= peak_rate * ramp {
            (peak_rate * delta.signum(), delta.abs() / peak_rate - ramp)
        } else {
            (delta / ramp, 0.0)
        };
        Self {
            start,
            rate,
            ramp,
            hold,
        }
    }

    fn end(&self) -> f64 {
        self.start + 2.0 * self.ramp + self.hold
    }

    /// Heading change accumulated at time `t` (radians).
    fn heading(&self, t: f64) -> f64 {
        let (r, h) = (self.ramp, self.hold);
        let u = t - self.start;
        let integral = if u <= 0.0 {
            0.0
        } else if u <= r {
            0.5 * (u - r / PI * (PI * u / r).sin())
        } else if u <= r + h {
            0.5 * r + (u - r)
        } else if u <= 2.0 * r + h {
            let w = u - r - h;
            0.5 * r + h + 0.5 * (w + r / PI * (PI * w / r).sin())
        } else {
            r + h
        };
        self.rate * integral
    }
}

/// The formation's turn schedule up to `t_end` seconds.
fn schedule(plan: &RoutePlan, t_end: f64) -> Vec<Turn> {
    let peak = G * plan.bank_peak_deg.to_radians().tan() / plan.speed_mean;
    let mut turns = vec![Turn::new(
        plan.inbound_s,
        plan.first_turn_deg.to_radians(),
        peak,
        plan.ramp_s,
    )];
    let mut j: u64 = 0;
    while turns.last().is_some_and(|t| t.end() < t_end) {
        let start = turns.last().map_or(0.0, |t| t.end()) + plan.leg_s;
        let flips = j - j / u64::from(plan.strips);
        let sign =
            plan.first_sweep_sign.signum() * if flips.is_multiple_of(2) { 1.0 } else { -1.0 };
        turns.push(Turn::new(start, sign * PI, peak, plan.ramp_s));
        j += 1;
    }
    turns
}

struct Flight<'a> {
    plan: &'a RoutePlan,
    turns: Vec<Turn>,
}

impl Flight<'_> {
    fn heading(&self, uav: usize, t: f64) -> f64 {
        let tl = t - self.plan.turn_delay_s[uav];
        let mut psi = self.plan.heading0_deg.to_radians();
        for turn in &self.turns {
            if turn.start >= tl {
                break;
            }
            psi += turn.heading(tl);
        }
        if let Some(w) = &self.plan.wobble {
            psi += Wobble::eval(&w.heading[uav], t);
        }
        psi
    }

    fn speed(&self, uav: usize, t: f64) -> f64 {
        let p = self.plan;
        let mut s = p.speed_mean
            + p.speed_amp * (2.0 * PI * t / p.speed_period_s[uav] + p.speed_phase[uav]).sin();
        if let Some(w) = &p.wobble {
            s += Wobble::eval(&w.speed[uav], t);
        }
        s
    }

    fn horizontal_velocity(&self, uav: usize, t: f64) -> [f64; 2] {
        let psi = self.heading(uav, t);
        let s = self.speed(uav, t);
        [s * psi.sin(), s * psi.cos()]
    }

    /// Altitude and vertical speed (analytic).
    fn vertical(&self, uav: usize, t: f64) -> (f64, f64) {
        let p = self.plan;
        let w = 2.0 * PI / p.alt_period_s[uav];
        let arg = w * t + p.alt_phase[uav];
        (
            p.entry[uav][2] + p.alt_amp[uav] * arg.sin(),
            p.alt_amp[uav] * w * arg.cos(),
        )
    }
}

/// The truth of all [`UAVS`] UAVs for epochs `0..epochs` at [`RATE_HZ`],
/// sorted by (epoch, uav): row `epoch * UAVS + uav`. Positions in metres
/// (site ENU), velocities in m/s; `t_s = epoch / RATE_HZ`.
///
/// Errors: `epochs` of 0 or above [`MAX_EPOCHS`], or a non-physical plan.
pub fn generate(plan: &RoutePlan, epochs: u32) -> Result<Vec<TruthRow>, SimError> {
    if epochs == 0 || epochs > MAX_EPOCHS {
        return Err(SimError::BadEpochs(epochs));
    }
    plan.check()?;
    let t_end = f64::from(epochs) / RATE_HZ;
    let flight = Flight {
        plan,
        turns: schedule(plan, t_end),
    };
    let dt = 1.0 / RATE_HZ;
    let h = dt / SUBSTEPS as f64;
    let mut en: [[f64; 2]; UAVS] = std::array::from_fn(|i| [plan.entry[i][0], plan.entry[i][1]]);
    let mut rows = Vec::with_capacity(epochs as usize * UAVS);
    for epoch in 0..epochs {
        let t = f64::from(epoch) / RATE_HZ;
        for uav in 0..UAVS {
            if epoch > 0 {
                // Integrate from the previous epoch to this one.
                let t0 = f64::from(epoch - 1) / RATE_HZ;
                for s in 0..SUBSTEPS {
                    let a = t0 + s as f64 * h;
                    let v0 = flight.horizontal_velocity(uav, a);
                    let vm = flight.horizontal_velocity(uav, a + 0.5 * h);
                    let v1 = flight.horizontal_velocity(uav, a + h);
                    for ax in 0..2 {
                        en[uav][ax] += h / 6.0 * (v0[ax] + 4.0 * vm[ax] + v1[ax]);
                    }
                }
            }
            let v = flight.horizontal_velocity(uav, t);
            let (u, vu) = flight.vertical(uav, t);
            rows.push(TruthRow {
                epoch,
                t_s: t,
                uav,
                state: Kinematic {
                    pos: [en[uav][0], en[uav][1], u],
                    vel: [v[0], v[1], vu],
                },
            });
        }
    }
    Ok(rows)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sim::site::{STATIONS_ENU, distance};

    /// Measured envelope of a truth table.
    #[derive(Debug)]
    pub(crate) struct Envelope {
        pub speed: [f64; 2],
        pub bank_max_deg: f64,
        pub alt: [f64; 2],
        pub sep: [f64; 2],
        pub entry_dist: [f64; 2],
        pub fd_err_max: f64,
        pub vu_max: f64,
    }

    pub(crate) fn envelope(rows: &[TruthRow]) -> Envelope {
        let epochs = rows.len() / UAVS;
        let at = |k: usize, i: usize| &rows[k * UAVS + i].state;
        let mut e = Envelope {
            speed: [f64::MAX, 0.0],
            bank_max_deg: 0.0,
            alt: [f64::MAX, 0.0],
            sep: [f64::MAX, 0.0],
            entry_dist: [f64::MAX, 0.0],
            fd_err_max: 0.0,
            vu_max: 0.0,
        };
        let dt = 1.0 / RATE_HZ;
        for k in 0..epochs {
            for i in 0..UAVS {
                let s = at(k, i);
                assert_eq!(rows[k * UAVS + i].epoch as usize, k);
                assert_eq!(rows[k * UAVS + i].uav, i);
                let sp = s.vel[0].hypot(s.vel[1]);
                e.speed = [e.speed[0].min(sp), e.speed[1].max(sp)];
                e.alt = [e.alt[0].min(s.pos[2]), e.alt[1].max(s.pos[2])];
                e.vu_max = e.vu_max.max(s.vel[2].abs());
                for j in i + 1..UAVS {
                    let d = distance(&s.pos, &at(k, j).pos);
                    e.sep = [e.sep[0].min(d), e.sep[1].max(d)];
                }
                if k > 0 && k + 1 < epochs {
                    let (p0, p1) = (at(k - 1, i), at(k + 1, i));
                    let mut ah = 0.0;
                    for ax in 0..3 {
                        let fd = (p1.pos[ax] - p0.pos[ax]) / (2.0 * dt);
                        e.fd_err_max = e.fd_err_max.max((fd - s.vel[ax]).abs());
                        if ax < 2 {
                            let a = (p1.vel[ax] - p0.vel[ax]) / (2.0 * dt);
                            ah += a * a;
                        }
                    }
                    let bank = (ah.sqrt() / G).atan().to_degrees();
                    e.bank_max_deg = e.bank_max_deg.max(bank);
                }
            }
        }
        for i in 0..UAVS {
            let d = distance(&at(0, i).pos, &STATIONS_ENU[0]);
            e.entry_dist = [e.entry_dist[0].min(d), e.entry_dist[1].max(d)];
        }
        e
    }

    fn check_envelope(e: &Envelope) {
        assert!(e.speed[0] >= 85.0 && e.speed[1] <= 95.0, "{e:?}");
        assert!(e.bank_max_deg <= 30.0 && e.bank_max_deg > 20.0, "{e:?}");
        assert!(e.alt[0] > 4400.0 && e.alt[1] < 4600.0, "{e:?}");
        assert!(e.sep[0] >= 1500.0 && e.sep[1] <= 8000.0, "{e:?}");
        assert!(
            e.entry_dist[0] >= 30_000.0 && e.entry_dist[1] <= 45_000.0,
            "{e:?}"
        );
        assert!(e.fd_err_max < 0.005, "{e:?}");
        assert!(e.vu_max > 0.5 && e.vu_max < 3.0, "{e:?}");
    }

    #[test]
    fn paper_route_envelope() {
        let rows = generate(&RoutePlan::paper(), 6000).unwrap();
        assert_eq!(rows.len(), 6000 * UAVS);
        let e = envelope(&rows);
        eprintln!("paper route: {e:?}");
        check_envelope(&e);
    }

    #[test]
    fn replay_route_envelope() {
        let rows = generate(&RoutePlan::replay(2026), 6000).unwrap();
        let e = envelope(&rows);
        eprintln!("replay route: {e:?}");
        check_envelope(&e);
    }

    #[test]
    fn route_moves_inward_then_turns() {
        let rows = generate(&RoutePlan::paper(), DEFAULT_EPOCHS).unwrap();
        let d = |k: usize| distance(&rows[k * UAVS].state.pos, &STATIONS_ENU[0]);
        // Inbound: distance from BS0 falls by the 8 km flown straight in.
        assert!(d(0) - d(900) > 7_000.0, "{} {}", d(0), d(900));
        // The first search turn brings UAV0 onto a southbound leg (heading 180 deg).
        let v = rows[1500 * UAVS].state.vel;
        let heading = v[0].atan2(v[1]).to_degrees().rem_euclid(360.0);
        assert!((heading - 180.0).abs() < 1.0, "{heading}");
        // The pattern keeps the formation over the site.
        for r in &rows {
            assert!(distance(&r.state.pos, &STATIONS_ENU[0]) < 40_000.0);
        }
    }

    #[test]
    fn deterministic_and_rejects_bad_arguments() {
        let a = generate(&RoutePlan::replay(5), 50).unwrap();
        assert_eq!(a, generate(&RoutePlan::replay(5), 50).unwrap());
        assert_ne!(a, generate(&RoutePlan::replay(6), 50).unwrap());
        assert!(generate(&RoutePlan::paper(), 0).is_err());
        let mut bad = RoutePlan::paper();
        bad.speed_mean = f64::NAN;
        assert!(generate(&bad, 10).is_err());
    }
}
