//! From a dataset's runtime sizes to the core's compile-time sizes.
//!
//! `dgcc-core` fixes the UAV count `L`, the state dimension `N = 6 L`, the
//! station capacity `B` and the row capacity `M = (L - 1) + (B - 1)` as
//! const generics. The host serves any dataset with up to [`MAX_UAVS`] UAVs
//! and [`STATIONS`] stations by instantiating its generic code once per `L`
//! (the station capacity is fixed; the core's loops run to the epoch's row
//! count, so unused capacity costs nothing per epoch).

/// Station capacity `B` of every host-side filter.
pub const STATIONS: usize = 8;

/// Largest swarm the host instantiates.
pub const MAX_UAVS: usize = 8;

/// Calls `f::<L, N, M>(args..)` for the runtime UAV count `uavs`
/// (`N = 6 L`, `M = L + STATIONS - 2`), or evaluates `otherwise` when `uavs`
/// is 0 or above [`MAX_UAVS`]. `f` must be generic as
/// `fn f<const L: usize, const N: usize, const M: usize>(..)` and use
/// [`STATIONS`] for `B`.
///
/// ```ignore
/// dgcc_host::dispatch_uavs!(ds.meta.uavs, run_all(&ds, &cfg); else Err(Error::TooManyUavs))
/// ```
#[macro_export]
macro_rules! dispatch_uavs {
    ($uavs:expr, $f:ident ( $($arg:expr),* $(,)? ); else $otherwise:expr) => {
        match $uavs {
            1 => $f::<1, 6, 7>($($arg),*),
            2 => $f::<2, 12, 8>($($arg),*),
            3 => $f::<3, 18, 9>($($arg),*),
            4 => $f::<4, 24, 10>($($arg),*),
            5 => $f::<5, 30, 11>($($arg),*),
            6 => $f::<6, 36, 12>($($arg),*),
            7 => $f::<7, 42, 13>($($arg),*),
            8 => $f::<8, 48, 14>($($arg),*),
            _ => $otherwise,
        }
    };
}

/// The node type of a host-side filter for `L` UAVs (`N`, `M` as above).
pub type HostNode<T, const L: usize, const N: usize, const M: usize> =
    dgcc_core::Node<T, L, N, STATIONS, M>;

/// The single-UAV node of S-EKF on the host.
pub type SingleNode<T> = dgcc_core::Node<T, 1, 6, STATIONS, 7>;

#[cfg(test)]
mod tests {
    use super::*;

    fn sizes<const L: usize, const N: usize, const M: usize>() -> Option<(usize, usize, usize)> {
        // Building a node checks N = 6 L and M = L + B - 2 at compile time.
        let site = dgcc_core::Site::<f64, STATIONS>::new(&[[0.0; 3], [1.0, 0.0, 0.0]], 0).ok()?;
        let init = vec![dgcc_core::Kinematic::default(); L];
        HostNode::<f64, L, N, M>::new(
            0,
            dgcc_core::Algorithm::DEkf,
            Default::default(),
            site,
            &init,
        )
        .ok()?;
        Some((L, N, M))
    }

    #[test]
    fn every_supported_swarm_size_instantiates() {
        for uavs in 1..=MAX_UAVS {
            let got = dispatch_uavs!(uavs, sizes(); else None);
            assert_eq!(got, Some((uavs, 6 * uavs, uavs + STATIONS - 2)));
        }
        assert_eq!(dispatch_uavs!(0usize, sizes(); else None), None);
        assert_eq!(dispatch_uavs!(9usize, sizes(); else None), None);
    }
}
