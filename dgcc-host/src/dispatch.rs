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

/// Largest swarm of the local-state mode (`dgcc run --mode local`): every
/// UAV is its own [`LocalHostNode`], whose size does not depend on the
/// swarm's (UAV ids are the message's `u8` sender).
pub const MAX_LOCAL_UAVS: usize = 255;

/// Neighbour capacity `K` of the host's local-state nodes: a UAV that hears
/// more uses the [`LOCAL_NEIGHBOURS`] nearest by its own estimate (8: the
/// global mode's largest swarm minus one, so that every swarm the global
/// mode runs, local mode runs with every neighbour; the CI gain of a ninth
/// neighbour at the same accuracy is small, docs/algorithm.md
/// "Local-state mode").
pub const LOCAL_NEIGHBOURS: usize = 8;

/// The host's local-state node (`K` = [`LOCAL_NEIGHBOURS`], `B` = [`STATIONS`]).
pub type LocalHostNode<T> = dgcc_core::LocalNode<T, LOCAL_NEIGHBOURS, STATIONS, { STATIONS - 1 }>;

/// Calls `f::<L, N, M>(args..)` for the runtime UAV count `uavs`, or
/// `f::<T, L, N, M>(args..)` when a scalar type `T` is given, with
/// `N = 6 L` and `M = L + STATIONS - 2` derived from `L` (and [`STATIONS`])
/// in the macro, for `L` in `1..=MAX_UAVS`; evaluates `otherwise` when
/// `uavs` is 0 or above [`MAX_UAVS`]. `f` must be generic as
/// `fn f<const L: usize, const N: usize, const M: usize>(..)` (with a
/// leading scalar type parameter in the second form) and use [`STATIONS`]
/// for `B`.
///
/// ```ignore
/// dgcc_host::dispatch_uavs!(ds.meta.uavs, run_all(&ds, &cfg); else Err(Error::TooManyUavs))
/// dgcc_host::dispatch_uavs!(ds.meta.uavs, f32, run_all(&ds, &cfg); else Err(Error::TooManyUavs))
/// ```
#[macro_export]
macro_rules! dispatch_uavs {
    ($uavs:expr, $t:ty, $f:ident ( $($arg:expr),* $(,)? ); else $otherwise:expr) => {
        $crate::dispatch_uavs!(@typed $uavs, $t, $f, ($($arg),*), $otherwise; 1 2 3 4 5 6 7 8)
    };
    ($uavs:expr, $f:ident ( $($arg:expr),* $(,)? ); else $otherwise:expr) => {
        $crate::dispatch_uavs!(@sizes $uavs, $f, ($($arg),*), $otherwise; 1 2 3 4 5 6 7 8)
    };
    (@typed $uavs:expr, $t:ty, $f:ident, $args:tt, $otherwise:expr; $($l:literal)*) => {
        match $uavs {
            $($l => $f::<$t, $l, { 6 * $l }, { $l + $crate::dispatch::STATIONS - 2 }> $args,)*
            _ => $otherwise,
        }
    };
    (@sizes $uavs:expr, $f:ident, $args:tt, $otherwise:expr; $($l:literal)*) => {
        match $uavs {
            $($l => $f::<$l, { 6 * $l }, { $l + $crate::dispatch::STATIONS - 2 }> $args,)*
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
        // The list of arms covers exactly 1..=MAX_UAVS.
        assert_eq!(
            dispatch_uavs!(MAX_UAVS, sizes(); else None).map(|s| s.0),
            Some(MAX_UAVS)
        );
    }

    fn width<T, const L: usize, const N: usize, const M: usize>() -> (usize, usize) {
        (core::mem::size_of::<T>(), N)
    }

    #[test]
    fn the_scalar_type_is_carried() {
        assert_eq!(dispatch_uavs!(3usize, f32, width(); else (0, 0)), (4, 18));
        assert_eq!(dispatch_uavs!(2usize, f64, width(); else (0, 0)), (8, 12));
    }
}
