//! The in-memory form of a docs/formats.md dataset (one directory).
//!
//! Units: metres, seconds, metres per second; positions in the dataset's local
//! ENU frame (spec §1). Ids are 0-based. The reader guarantees every invariant
//! stated on a field; code that builds a `Dataset` by hand (the simulator)
//! must keep them too (`Dataset::validate` checks them).

/// `dataset.toml`: format version, name, rate, UAV count, frame and periods.
#[derive(Clone, Debug, PartialEq)]
pub struct Meta {
    /// Only 1 is known.
    pub format_version: u32,
    pub name: String,
    /// Epoch rate in Hz (> 0); the nominal epoch period is `1 / rate_hz`.
    pub rate_hz: f64,
    /// Number of UAVs; UAV ids are `0..uavs`.
    pub uavs: usize,
    /// Free text describing the frame.
    pub frame: String,
    /// Named evaluation periods (half-open epoch windows).
    pub periods: Vec<Period>,
}

/// A named evaluation period: half-open epoch windows `[start, end)`, for one UAV or all.
#[derive(Clone, Debug, PartialEq)]
pub struct Period {
    pub name: String,
    /// `None`: the period applies to every UAV.
    pub uav: Option<usize>,
    pub epochs: Vec<[u32; 2]>,
}

/// One base station (pseudolite) in the local ENU frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Station {
    pub id: usize,
    /// East, north, up in metres.
    pub enu: [f64; 3],
}

/// The site: stations sorted by ascending id, exactly one designated reference.
#[derive(Clone, Debug, PartialEq)]
pub struct Site {
    pub stations: Vec<Station>,
    /// Id (not index) of the designated reference station.
    pub reference: usize,
    /// When the site was read from `site_geodetic.csv`: the WGS-84 origin
    /// (lat_deg, lon_deg, h_m) of the ENU frame (the reference station).
    pub geodetic_origin: Option<[f64; 3]>,
}

/// A U-B range row of `ub.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UbRow {
    pub epoch: u32,
    pub t_s: f64,
    pub uav: usize,
    pub station: usize,
    /// Corrected range in metres (finite, > 0).
    pub range_m: f64,
}

/// A U-U range row of `uu.csv`: the copy UAV `uav` holds of its link to `peer`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UuRow {
    pub epoch: u32,
    pub t_s: f64,
    pub uav: usize,
    pub peer: usize,
    /// Two-way range in metres (finite, > 0).
    pub range_m: f64,
}

/// Position and velocity of one UAV.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematic {
    /// East, north, up in metres.
    pub pos: [f64; 3],
    /// East, north, up velocity in m/s.
    pub vel: [f64; 3],
}

/// A `truth.csv` row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthRow {
    pub epoch: u32,
    pub t_s: f64,
    pub uav: usize,
    pub state: Kinematic,
}

/// A whole dataset. Rows are sorted by (epoch, uav, station|peer); epochs ascend.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    pub meta: Meta,
    pub site: Site,
    pub ub: Vec<UbRow>,
    pub uu: Vec<UuRow>,
    /// `init.csv`, indexed by UAV id, when present.
    pub init: Option<Vec<Kinematic>>,
    /// `truth.csv`, when present.
    pub truth: Option<Vec<TruthRow>>,
}
