//! Fixed-wing routes of spec §9: three UAVs at 85-95 m/s, about 4500 m,
//! 10 Hz, entering from the periphery inward, then a search pattern of
//! coordinated turns. Two named routes ([`Route`]): `paper`, the revised
//! route whose pattern lies over the network (inside the hull of BS0-BS3,
//! >= 4 stations above 10 deg), and `east`, the earlier route beside it.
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
//! pattern stays over its area for any epoch count. The first leg may be
//! longer than the others (`first_leg_s`): the later legs then cover its
//! last `leg_s`.
//!
//! Trajectories do not depend on any Monte Carlo seed; the replay preset
//! adds a fixed-seed wobble ([`Wobble`]).

use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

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
    /// Duration of the first straight search leg, seconds (>= `leg_s`; equal
    /// to it for a plain lawnmower; longer when the first leg also carries
    /// the formation from the inbound's end into the search area: the later
    /// legs then cover only its last `leg_s`).
    pub first_leg_s: f64,
    /// Duration of every later straight search leg, seconds.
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

/// The named routes of the simulated scenarios.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Route {
    /// The revised route of spec §9 ([`RoutePlan::paper`]): a search
    /// pattern over the network, as the paper's.
    #[default]
    Paper,
    /// The earlier eastern route ([`RoutePlan::east`]): a search pattern
    /// 10-25 km east of BS0, outside the BS0-BS3 hull, for studies of weak
    /// geometry.
    East,
}

impl Route {
    /// Every route.
    pub const ALL: [Route; 2] = [Route::Paper, Route::East];

    /// The name: `paper` or `east`.
    pub fn name(self) -> &'static str {
        match self {
            Route::Paper => "paper",
            Route::East => "east",
        }
    }

    /// The route of a name (case-insensitive).
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        Route::ALL
            .into_iter()
            .find(|r| r.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| SimError::UnknownRoute(name.into()))
    }
}

impl fmt::Display for Route {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Route {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        Route::from_name(s)
    }
}

impl RoutePlan {
    /// The plan of a named route.
    pub fn of(route: Route) -> Self {
        match route {
            Route::Paper => Self::paper(),
            Route::East => Self::east(),
        }
    }

    /// The route of the simulated scenarios (Exp. 1-4), spec §9 revised:
    /// a search pattern over the network.
    ///
    /// * Entry 25.0-26.4 km (slant range) north-west of BS0, beyond BS2,
    ///   in a formation of 1.6-2.6 km; inbound heading 147.4 deg (towards
    ///   BS0) at 87.5-94.5 m/s (fastest on the inbound), ending at 57.8-59.8 s
    ///   (epoch < 600) inside the hull of BS0-BS3, in its corner at BS2.
    /// * A right turn of 54 deg onto 201.4 deg, along the hull's western edge
    ///   BS2-BS3 towards BS3, for 93 s: the formation leaves the corner at
    ///   BS2, where only BS0-BS2 are above 10 deg, within 20-40 s.
    /// * A lawnmower over the last 43 s of that leg: legs of 43 s along
    ///   201.4 / 21.4 deg, each 180 deg left turn (peak bank 27 deg) stepping
    ///   3.2 km east-south-east, reversing after 2 turns; 11 km by 9 km, in
    ///   the west of the hull (about 8-16 km west and 1-12 km north of BS0),
    ///   where BS0-BS3 are all above 10 deg.
    /// * Altitudes 4545-4575 m (+-12-15 m): the upper end of "about 4500 m"
    ///   widens the region with 4 stations above 10 deg.
    ///
    /// Why these numbers: a 10 deg mask at ~4500 m reaches ~25 km; the
    /// points of the hull with >= 4 stations above it lie within 18.8 km of
    /// BS0, an entry >= 25 km out and an inbound of < 60 s end >= 19 km out,
    /// and of the hull only its corners at BS2 and BS3 reach that far; from
    /// the corner at BS2 the 4-station region is 1-4 km away, from BS3 5 km.
    /// So, from the inbound's end on, every UAV-epoch is inside the hull
    /// (margin >= 88 m), and >= 4 stations are above 10 deg in 90.6 % of
    /// the UAV-epochs of 4200 epochs and in 98.2 % of 20000; the rest is
    /// the first 20-40 s after the inbound.
    pub fn paper() -> Self {
        Self {
            entry: [
                [-15_380.0, 19_280.0, 4_560.0],
                [-13_470.0, 20_660.0, 4_575.0],
                [-15_090.0, 21_110.0, 4_545.0],
            ],
            heading0_deg: 147.4,
            inbound_s: 57.8,
            first_turn_deg: 54.0,
            first_leg_s: 93.0,
            leg_s: 43.0,
            first_sweep_sign: -1.0,
            strips: 2,
            bank_peak_deg: 27.0,
            ramp_s: 5.0,
            turn_delay_s: [0.0, 1.0, 2.0],
            speed_mean: 91.0,
            speed_amp: 3.5,
            speed_period_s: [140.0, 170.0, 110.0],
            // Fastest at 30 s, in the middle of the inbound.
            speed_phase: [0.22, 0.46, -0.14],
            alt_amp: [15.0, 12.0, 15.0],
            alt_period_s: [100.0, 130.0, 85.0],
            alt_phase: [0.0, 1.5, 3.0],
            wobble: None,
        }
    }

    /// The earlier route of the simulated scenarios, kept for studies of
    /// weak geometry: entry 32-35 km ENE of BS0 heading south-west, 90 s
    /// inbound, then north-south search legs of 40 s stepping west, peak
    /// bank 27 deg. The pattern lies 10-25 km east of BS0, outside the
    /// BS0-BS3 hull, so every station is on one side of the formation and
    /// under a 10 deg mask 45 % of the UAV-epochs see <= 3 stations.
    pub fn east() -> Self {
        Self {
            entry: [
                [30_500.0, 9_000.0, 4_500.0],
                [32_500.0, 11_500.0, 4_560.0],
                [33_100.0, 6_600.0, 4_440.0],
            ],
            heading0_deg: 230.0,
            inbound_s: 90.0,
            first_turn_deg: -50.0,
            first_leg_s: 40.0,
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

    /// The "recorded-style" route of the semi-physical replay: the paper
    /// route ([`RoutePlan::paper`]) with its entries moved 17.7 km back
    /// along its inbound line (195 s at the mean speed), to 42.6-44.2 km
    /// north-west of BS0, so that the inbound lasts 252.8 s: the first 200 s
    /// are flown far from most stations (beyond 36 km of BS0, BS1 and BS3 at
    /// first, of BS3 until about 100 s; BS4 and BS5 out of reach
    /// throughout), then the search pattern lies over the network exactly as
    /// the paper route's. The formation is 20 % wider and the speed
    /// variation 2 m/s instead of 3.5, to make room for a fixed-seed wobble of
    /// at most 1.5 deg heading and 1.5 m/s speed.
    pub fn replay(wobble_seed: u64) -> Self {
        Self {
            entry: [
                [-24_940.0, 34_230.0, 4_560.0],
                [-22_650.0, 35_890.0, 4_575.0],
                [-24_590.0, 36_430.0, 4_545.0],
            ],
            inbound_s: 252.8,
            speed_amp: 2.0,
            wobble: Some(Wobble::from_seed(wobble_seed, 1.5, 1.5)),
            ..Self::paper()
        }
    }

    /// Time at which UAV `uav`'s inbound leg ends (its first turn begins), seconds.
    pub fn inbound_end_s(&self, uav: usize) -> f64 {
        self.inbound_s + self.turn_delay_s[uav]
    }

    /// The first epoch at which every UAV has ended its inbound leg.
    pub fn inbound_end_epoch(&self) -> u32 {
        let t = (0..UAVS).map(|i| self.inbound_end_s(i)).fold(0.0, f64::max);
        (t * RATE_HZ).ceil() as u32
    }

    fn check(&self) -> Result<(), SimError> {
        let finite = self.entry.iter().flatten().all(|v| v.is_finite())
            && [
                self.heading0_deg,
                self.inbound_s,
                self.first_turn_deg,
                self.first_leg_s,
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
            && self.first_leg_s >= self.leg_s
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
pub(crate) struct Turn {
    pub(crate) start: f64,
    /// Signed peak turn rate, rad/s.
    rate: f64,
    ramp: f64,
    hold: f64,
}

impl Turn {
    /// A turn of signed heading change `delta` (rad) from `start` (s) with
    /// peak rate `peak_rate` (rad/s) and roll-in / roll-out `ramp` (s).
    pub(crate) fn new(start: f64, delta: f64, peak_rate: f64, ramp: f64) -> Self {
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

    /// When the turn ends (roll-out complete), seconds.
    pub(crate) fn end(&self) -> f64 {
        self.start + 2.0 * self.ramp + self.hold
    }

    /// Heading change accumulated at time `t` (radians).
    pub(crate) fn heading(&self, t: f64) -> f64 {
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
        let leg = if j == 0 { plan.first_leg_s } else { plan.leg_s };
        let start = turns.last().map_or(0.0, |t| t.end()) + leg;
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
    use crate::sim::site::{STATIONS_ENU, distance, elevation};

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
            // Slant distance of the entry to BS0's antenna.
            let d = distance(&at(0, i).pos, &STATIONS_ENU[0]);
            e.entry_dist = [e.entry_dist[0].min(d), e.entry_dist[1].max(d)];
        }
        e
    }

    /// The envelope of spec §9 shared by every route: 85-95 m/s, bank <= 30
    /// deg (and > 20: the turns are real), about 4500 m, UAVs 1.5-8 km apart,
    /// velocity the derivative of position, gentle climb rates; entry
    /// between `entry_km` km (slant range to BS0).
    fn check_envelope(e: &Envelope, entry_km: [f64; 2]) {
        assert!(e.speed[0] >= 85.0 && e.speed[1] <= 95.0, "{e:?}");
        assert!(e.bank_max_deg <= 30.0 && e.bank_max_deg > 20.0, "{e:?}");
        assert!(e.alt[0] > 4400.0 && e.alt[1] < 4600.0, "{e:?}");
        assert!(e.sep[0] >= 1500.0 && e.sep[1] <= 8000.0, "{e:?}");
        assert!(
            e.entry_dist[0] >= 1e3 * entry_km[0] && e.entry_dist[1] <= 1e3 * entry_km[1],
            "{e:?}"
        );
        assert!(e.fd_err_max < 0.005, "{e:?}");
        assert!(e.vu_max > 0.5 && e.vu_max < 3.0, "{e:?}");
    }

    /// The convex hull of BS0-BS3 (spec §9), counter-clockwise: BS3, BS0, BS1, BS2.
    pub(crate) const HULL: [usize; 4] = [3, 0, 1, 2];

    /// Signed horizontal distance (m) of `p` inside the hull of BS0-BS3:
    /// positive inside, the distance to the nearest edge's line.
    pub(crate) fn hull_margin(p: &[f64; 3]) -> f64 {
        let mut m = f64::MAX;
        for n in 0..HULL.len() {
            let a = STATIONS_ENU[HULL[n]];
            let b = STATIONS_ENU[HULL[(n + 1) % HULL.len()]];
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let c = (ex * (p[1] - a[1]) - ey * (p[0] - a[0])) / ex.hypot(ey);
            m = m.min(c);
        }
        m
    }

    /// Stations of the six-station site above `mask_deg` at `p` (geometry).
    pub(crate) fn above_mask(p: &[f64; 3], mask_deg: f64) -> usize {
        STATIONS_ENU
            .iter()
            .filter(|s| elevation(s, p) >= mask_deg.to_radians())
            .count()
    }

    /// From each UAV's inbound end on (`from_epoch` per UAV): the smallest
    /// hull margin (m) and the share of UAV-epochs with >= 4 stations above
    /// 10 deg.
    pub(crate) fn over_network(rows: &[TruthRow], from_epoch: [u32; UAVS]) -> (f64, f64) {
        let (mut margin, mut good, mut n) = (f64::MAX, 0usize, 0usize);
        for r in rows.iter().filter(|r| r.epoch >= from_epoch[r.uav]) {
            margin = margin.min(hull_margin(&r.state.pos));
            good += usize::from(above_mask(&r.state.pos, 10.0) >= 4);
            n += 1;
        }
        (margin, good as f64 / n as f64)
    }

    fn inbound_ends(plan: &RoutePlan) -> [u32; UAVS] {
        std::array::from_fn(|i| (plan.inbound_end_s(i) * RATE_HZ).ceil() as u32)
    }

    #[test]
    fn hull_is_counter_clockwise_and_convex() {
        for n in 0..4 {
            let [a, b, c] = [0, 1, 2].map(|d| STATIONS_ENU[HULL[(n + d) % 4]]);
            let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
            assert!(cross > 0.0, "turn at BS{}", HULL[(n + 1) % 4]);
        }
        // BS0-BS3 are its vertices (margin 0), BS4 and BS5 are outside.
        for id in 0..4 {
            assert!(hull_margin(&STATIONS_ENU[id]).abs() < 1e-9);
        }
        assert!(hull_margin(&STATIONS_ENU[4]) < -5_000.0);
        assert!(hull_margin(&STATIONS_ENU[5]) < -5_000.0);
        assert!(hull_margin(&[-6000.0, 3000.0, 0.0]) > 5_000.0);
    }

    #[test]
    fn route_names_round_trip() {
        for r in Route::ALL {
            assert_eq!(Route::from_name(r.name()), Ok(r));
            assert_eq!(r.to_string().parse::<Route>(), Ok(r));
        }
        assert_eq!(Route::default(), Route::Paper);
        assert_eq!("EAST".parse::<Route>(), Ok(Route::East));
        assert!(matches!(
            Route::from_name("west"),
            Err(SimError::UnknownRoute(_))
        ));
        assert_eq!(RoutePlan::of(Route::Paper), RoutePlan::paper());
        assert_eq!(RoutePlan::of(Route::East), RoutePlan::east());
    }

    /// The revised route of spec §9, over 20000 epochs (so the sweeps of the
    /// lawnmower repeat many times): entry 25-45 km from BS0 (slant range),
    /// inbound ended before epoch 600, from each UAV's inbound end on every
    /// UAV-epoch inside the hull of BS0-BS3, and >= 4 stations above 10 deg
    /// in >= 90 % of the UAV-epochs at the default length (4200 epochs) and
    /// over the long run.
    #[test]
    fn paper_route_lies_over_the_network() {
        let plan = RoutePlan::paper();
        let rows = generate(&plan, 20_000).unwrap();
        let e = envelope(&rows);
        eprintln!("paper route: {e:?}");
        check_envelope(&e, [25.0, 45.0]);
        assert!(
            plan.inbound_end_epoch() < 600,
            "{}",
            plan.inbound_end_epoch()
        );
        let ends = inbound_ends(&plan);
        let short = &rows[..DEFAULT_EPOCHS as usize * UAVS];
        let (m_short, f_short) = over_network(short, ends);
        let (m_long, f_long) = over_network(&rows, ends);
        eprintln!(
            "paper route: hull margin {m_short:.0} / {m_long:.0} m, >= 4 stations above 10 deg \
             {f_short:.4} / {f_long:.4} (4200 / 20000 epochs)"
        );
        assert!(m_long > 0.0 && m_short >= m_long, "{m_short} {m_long}");
        assert!(f_short >= 0.90, "{f_short}");
        assert!(f_long >= 0.97, "{f_long}");
        // Before the inbound end the formation is outside the 4-station
        // region (it enters from the periphery), and at epoch 0 outside the hull.
        for r in &rows[..UAVS] {
            assert!(hull_margin(&r.state.pos) < 0.0, "{r:?}");
            assert!(above_mask(&r.state.pos, 10.0) <= 3, "{r:?}");
        }
        // Every station of the hull is above 10 deg for most of the pattern:
        // the formation is surrounded, not beside the network.
        let from = plan.inbound_end_epoch() as usize + 600;
        let all_four = rows[from * UAVS..]
            .iter()
            .filter(|r| {
                (0..4).all(|s| elevation(&STATIONS_ENU[s], &r.state.pos) >= 10f64.to_radians())
            })
            .count() as f64
            / (rows.len() - from * UAVS) as f64;
        eprintln!("paper route: BS0-BS3 all above 10 deg after the transit: {all_four:.4}");
        assert!(all_four >= 0.99, "{all_four}");
    }

    /// The east route is the former paper route, bit for bit (positions
    /// printed by the code before the routes were named).
    #[test]
    fn east_route_is_unchanged() {
        let rows = generate(&RoutePlan::east(), 20_000).unwrap();
        let at = |k: usize, i: usize| rows[k * UAVS + i].state;
        assert_eq!(at(0, 0).pos, [30500.0, 9000.0, 4500.0]);
        assert_eq!(
            at(0, 0).vel,
            [-68.943999880708, -57.85088487178855, 1.5707963267948968]
        );
        assert_eq!(
            at(599, 1).pos,
            [28366.402217767307, 8031.499625493463, 4531.497472660077]
        );
        assert_eq!(
            at(1500, 2).pos,
            [25725.07485570963, -3472.0081486776808, 4459.975805495437]
        );
        assert_eq!(
            at(4199, 0).pos,
            [13729.280395653821, -1272.113625186435, 4523.727403624757]
        );
        assert_eq!(
            at(19999, 1).pos,
            [19485.145618484465, -492.59788880484547, 4539.111983332316]
        );
        assert_eq!(
            at(19999, 1).vel,
            [68.16225868277958, -61.02004882006808, -1.040760345926759]
        );
        let e = envelope(&rows[..6000 * UAVS]);
        check_envelope(&e, [30.0, 45.0]);
        // Its weakness, the reason for the revised route: outside the hull,
        // and under a 10 deg mask many UAV-epochs see <= 3 stations.
        let plan = RoutePlan::east();
        let (m, f) = over_network(&rows[..DEFAULT_EPOCHS as usize * UAVS], inbound_ends(&plan));
        eprintln!("east route: hull margin {m:.0} m, >= 4 stations above 10 deg {f:.4}");
        assert!(m < -10_000.0 && f > 0.6 && f < 0.7, "{m} {f}");
    }

    #[test]
    fn replay_route_envelope() {
        let rows = generate(&RoutePlan::replay(2026), 6000).unwrap();
        let e = envelope(&rows);
        eprintln!("replay route: {e:?}");
        check_envelope(&e, [30.0, 45.0]);
    }

    #[test]
    fn paper_route_moves_inward_then_turns() {
        let plan = RoutePlan::paper();
        let rows = generate(&plan, DEFAULT_EPOCHS).unwrap();
        let end = plan.inbound_end_epoch() as usize;
        let d = |k: usize, i: usize| distance(&rows[k * UAVS + i].state.pos, &STATIONS_ENU[0]);
        for i in 0..UAVS {
            // Inbound: straight, at least 5 km closer to BS0 at its end.
            assert!(d(0, i) - d(end, i) > 5_000.0, "{} {}", d(0, i), d(end, i));
        }
        // The first turn changes the heading by first_turn_deg.
        let heading = |k: usize| {
            let v = rows[k * UAVS].state.vel;
            v[0].atan2(v[1]).to_degrees().rem_euclid(360.0)
        };
        assert!((heading(end - 10) - plan.heading0_deg).abs() < 2.0);
        let after = (plan.heading0_deg + plan.first_turn_deg).rem_euclid(360.0);
        let k = end + 300;
        assert!((heading(k) - after).abs() < 2.0, "{} {after}", heading(k));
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
        let mut bad = RoutePlan::paper();
        bad.first_leg_s = bad.leg_s - 1.0;
        assert!(generate(&bad, 10).is_err());
        // A longer run is the shorter one continued.
        let short = generate(&RoutePlan::paper(), 700).unwrap();
        let long = generate(&RoutePlan::paper(), 1400).unwrap();
        assert_eq!(short[..], long[..short.len()]);
    }
}
