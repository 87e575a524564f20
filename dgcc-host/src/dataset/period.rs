//! Period names (`[[period]]` `name` in `dataset.toml`, the `period` column
//! of the outputs; docs/formats.md): the names the simulator, the replay
//! and the evaluator give their periods, each spelled once here, and any
//! other name a dataset defines.

use std::convert::Infallible;
use std::fmt;
use std::hash::{Hash, Hasher};
use std::str::FromStr;

/// The name of an evaluation period.
///
/// Invariant: [`PeriodName::Named`] never holds the spelling of a known
/// name (the constructors [`PeriodName::new`], [`From`] and [`FromStr`]
/// map those to their case); equality, hashing and ordering compare
/// [`PeriodName::as_str`], so the invariant cannot make two equal names
/// differ. Reading a name and writing it back gives the same string.
#[derive(Clone)]
pub enum PeriodName {
    /// `all`: every evaluated epoch, every UAV (added by the evaluator when
    /// the dataset does not name it).
    All,
    /// `normal`: the epochs outside the fault windows.
    Normal,
    /// `post-convergence`: the simulated scenarios' epochs from 300 (30 s) on.
    PostConvergence,
    /// `first-200s`: the replay's epochs [0, 2000) (paper Table 6).
    First200s,
    /// `ub-anomaly`: the replay's natural U-B anomaly window.
    UbAnomaly,
    /// `uu-fault`: the U-U fault window (exp1-faults and the replay).
    UuFault,
    /// `ub-fault`: exp1-faults' U-B fault window.
    UbFault,
    /// `concurrent`: exp1-faults' concurrent U-U and U-B fault window.
    Concurrent,
    /// `f-ref`: faults-ref's fault on the reference station's range.
    FRef,
    /// `f-2st`: faults-multi's steps on two stations.
    F2st,
    /// `f-uu`: faults-multi's U-U fault.
    FUu,
    /// `f-nlos`: faults-nlos' NLOS episode.
    FNlos,
    /// `f-link`: faults-nlos' flaky link.
    FLink,
    /// `turn`: a UAV's turn epochs (`crate::turns`).
    Turn,
    /// `straight`: a UAV's straight-leg epochs (`crate::turns`).
    Straight,
    /// Any other name a dataset defines (free text).
    Named(String),
}

impl PeriodName {
    /// Every name with a case of its own, in declaration order.
    pub const KNOWN: [PeriodName; 15] = [
        PeriodName::All,
        PeriodName::Normal,
        PeriodName::PostConvergence,
        PeriodName::First200s,
        PeriodName::UbAnomaly,
        PeriodName::UuFault,
        PeriodName::UbFault,
        PeriodName::Concurrent,
        PeriodName::FRef,
        PeriodName::F2st,
        PeriodName::FUu,
        PeriodName::FNlos,
        PeriodName::FLink,
        PeriodName::Turn,
        PeriodName::Straight,
    ];

    /// The fault windows of the simulated fault families
    /// (`Scenario::fault_windows`), in the families' order: their
    /// complement is `normal`.
    pub const FAULT_WINDOWS: [PeriodName; 8] = [
        PeriodName::UuFault,
        PeriodName::UbFault,
        PeriodName::Concurrent,
        PeriodName::FRef,
        PeriodName::F2st,
        PeriodName::FUu,
        PeriodName::FNlos,
        PeriodName::FLink,
    ];

    /// The name spelled `name`: its case when it is known, else
    /// [`PeriodName::Named`].
    pub fn new(name: &str) -> Self {
        Self::KNOWN
            .into_iter()
            .find(|k| k.as_str() == name)
            .unwrap_or_else(|| PeriodName::Named(name.to_owned()))
    }

    /// The name as the files spell it.
    pub fn as_str(&self) -> &str {
        match self {
            PeriodName::All => "all",
            PeriodName::Normal => "normal",
            PeriodName::PostConvergence => "post-convergence",
            PeriodName::First200s => "first-200s",
            PeriodName::UbAnomaly => "ub-anomaly",
            PeriodName::UuFault => "uu-fault",
            PeriodName::UbFault => "ub-fault",
            PeriodName::Concurrent => "concurrent",
            PeriodName::FRef => "f-ref",
            PeriodName::F2st => "f-2st",
            PeriodName::FUu => "f-uu",
            PeriodName::FNlos => "f-nlos",
            PeriodName::FLink => "f-link",
            PeriodName::Turn => "turn",
            PeriodName::Straight => "straight",
            PeriodName::Named(s) => s,
        }
    }

    /// Whether this is the fault window of a simulated fault family
    /// ([`PeriodName::FAULT_WINDOWS`]).
    pub fn is_fault_window(&self) -> bool {
        Self::FAULT_WINDOWS.contains(self)
    }
}

impl PartialEq for PeriodName {
    fn eq(&self, other: &Self) -> bool {
        self.as_str() == other.as_str()
    }
}

impl Eq for PeriodName {}

impl Hash for PeriodName {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.as_str().hash(state);
    }
}

impl PartialOrd for PeriodName {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for PeriodName {
    /// The order of the spellings.
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.as_str().cmp(other.as_str())
    }
}

/// Debug-prints as the spelling does (`"uu-fault"`), so messages that quote
/// a name read as they did when names were strings.
impl fmt::Debug for PeriodName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl fmt::Display for PeriodName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for PeriodName {
    type Err = Infallible;
    /// Every string is a period name; see [`PeriodName::new`].
    fn from_str(s: &str) -> Result<Self, Infallible> {
        Ok(Self::new(s))
    }
}

impl From<&str> for PeriodName {
    fn from(s: &str) -> Self {
        Self::new(s)
    }
}

impl From<String> for PeriodName {
    fn from(s: String) -> Self {
        match Self::new(&s) {
            PeriodName::Named(_) => PeriodName::Named(s),
            known => known,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_names_round_trip_through_their_spelling() {
        for k in PeriodName::KNOWN {
            let s = k.to_string();
            assert_eq!(s.parse::<PeriodName>(), Ok(k.clone()));
            assert!(!matches!(PeriodName::new(&s), PeriodName::Named(_)));
            assert_eq!(format!("{k:?}"), format!("{s:?}"));
        }
        let spellings: Vec<&str> = PeriodName::KNOWN.iter().map(|k| k.as_str()).collect();
        let mut unique = spellings.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), spellings.len());
    }

    #[test]
    fn free_names_keep_their_text() {
        let n = PeriodName::from(String::from("climb"));
        assert_eq!(n, PeriodName::Named("climb".into()));
        assert_eq!(n.as_str(), "climb");
        assert_eq!(PeriodName::from("uu-fault"), PeriodName::UuFault);
        assert_eq!(PeriodName::Named("all".into()), PeriodName::All);
        assert!(PeriodName::FLink.is_fault_window());
        assert!(!PeriodName::UbAnomaly.is_fault_window());
        assert!(!PeriodName::Named("f-x".into()).is_fault_window());
    }
}
