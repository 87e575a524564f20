//! WGS-84 geodetic <-> ECEF <-> local ENU conversion (host only, spec §1).
//!
//! Geodetic coordinates are `[lat_deg, lon_deg, h_m]`: latitude and longitude
//! in degrees, ellipsoidal height in metres. ECEF and ENU are in metres. The
//! ENU frame is the local tangent frame at a geodetic origin: east, north and
//! up (along the ellipsoid normal) axes, origin at the origin point itself.
//!
//! Standard formulas: geodetic -> ECEF with the prime-vertical radius
//! `N = a / sqrt(1 - e^2 sin^2 lat)`; ECEF -> ENU by the rotation
//! `[-sin lon, cos lon, 0; -sin lat cos lon, -sin lat sin lon, cos lat;
//!   cos lat cos lon, cos lat sin lon, sin lat]` of the ECEF difference;
//! ECEF -> geodetic by fixed-point iteration on the latitude (converges to
//! machine precision within a few iterations for any point outside the
//! Earth's centre region).

/// WGS-84 semi-major axis, metres.
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared, `f (2 - f)`.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// Geodetic `[lat_deg, lon_deg, h_m]` to ECEF metres.
pub fn geodetic_to_ecef(geo: [f64; 3]) -> [f64; 3] {
    let (lat, lon, h) = (geo[0].to_radians(), geo[1].to_radians(), geo[2]);
    let (sl, cl) = lat.sin_cos();
    let (so, co) = lon.sin_cos();
    let n = WGS84_A / (1.0 - WGS84_E2 * sl * sl).sqrt();
    [
        (n + h) * cl * co,
        (n + h) * cl * so,
        (n * (1.0 - WGS84_E2) + h) * sl,
    ]
}

/// ECEF metres to geodetic `[lat_deg, lon_deg, h_m]`.
///
/// Iterates `lat = atan2(z + e^2 N sin lat, p)` and uses the height formula
/// `h = p cos lat + z sin lat - a sqrt(1 - e^2 sin^2 lat)`, which stays exact
/// at the poles.
pub fn ecef_to_geodetic(ecef: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = ecef;
    let p = x.hypot(y);
    let lon = y.atan2(x);
    let mut lat = z.atan2(p * (1.0 - WGS84_E2));
    for _ in 0..20 {
        let s = lat.sin();
        let n = WGS84_A / (1.0 - WGS84_E2 * s * s).sqrt();
        let next = (z + WGS84_E2 * n * s).atan2(p);
        let done = (next - lat).abs() < 1e-15;
        lat = next;
        if done {
            break;
        }
    }
    let (sl, cl) = lat.sin_cos();
    let h = p * cl + z * sl - WGS84_A * (1.0 - WGS84_E2 * sl * sl).sqrt();
    [lat.to_degrees(), lon.to_degrees(), h]
}

/// The rows of the ECEF -> ENU rotation at a geodetic origin.
fn rotation(origin: [f64; 3]) -> [[f64; 3]; 3] {
    let (sl, cl) = origin[0].to_radians().sin_cos();
    let (so, co) = origin[1].to_radians().sin_cos();
    [
        [-so, co, 0.0],
        [-sl * co, -sl * so, cl],
        [cl * co, cl * so, sl],
    ]
}

/// Geodetic point to ENU metres about a geodetic origin (both `[lat_deg, lon_deg, h_m]`).
pub fn geodetic_to_enu(point: [f64; 3], origin: [f64; 3]) -> [f64; 3] {
    let p = geodetic_to_ecef(point);
    let o = geodetic_to_ecef(origin);
    let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
    let r = rotation(origin);
    [0, 1, 2].map(|i| r[i][0] * d[0] + r[i][1] * d[1] + r[i][2] * d[2])
}

/// ENU metres about a geodetic origin back to a geodetic point (the inverse of
/// [`geodetic_to_enu`]).
pub fn enu_to_geodetic(enu: [f64; 3], origin: [f64; 3]) -> [f64; 3] {
    let r = rotation(origin);
    let o = geodetic_to_ecef(origin);
    // ECEF difference = R^T enu.
    let d = [0, 1, 2].map(|j| r[0][j] * enu[0] + r[1][j] * enu[1] + r[2][j] * enu[2]);
    ecef_to_geodetic([o[0] + d[0], o[1] + d[1], o[2] + d[2]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    #[test]
    fn ecef_known_values() {
        // Equator / prime meridian: x = a.
        let e = geodetic_to_ecef([0.0, 0.0, 0.0]);
        assert!(close(e, [WGS84_A, 0.0, 0.0], 1e-9), "{e:?}");
        // Equator, 90 deg east, 100 m up.
        let e = geodetic_to_ecef([0.0, 90.0, 100.0]);
        assert!(close(e, [0.0, WGS84_A + 100.0, 0.0], 1e-6), "{e:?}");
        // North pole: z = b = 6356752.314245 m (WGS-84 semi-minor axis).
        let e = geodetic_to_ecef([90.0, 0.0, 0.0]);
        assert!(close(e, [0.0, 0.0, 6_356_752.314_245], 1e-5), "{e:?}");
        // 45 N 45 E: N = a / sqrt(1 - e^2/2) = 6388838.2901 m, x = y = N/2.
        let e = geodetic_to_ecef([45.0, 45.0, 0.0]);
        assert!((e[0] - 3_194_419.145_06).abs() < 1e-3, "{e:?}");
        assert!((e[1] - e[0]).abs() < 1e-6);
        assert!((e[2] - 4_487_348.408_87).abs() < 1e-3, "{e:?}");
    }

    #[test]
    fn origin_maps_to_zero() {
        let o = [31.2304, 121.4737, 12.5];
        assert_eq!(geodetic_to_enu(o, o), [0.0, 0.0, 0.0]);
    }

    #[test]
    fn height_change_is_up() {
        let o = [47.3769, 8.5417, 408.0];
        let enu = geodetic_to_enu([o[0], o[1], o[2] + 4500.0], o);
        assert!(close(enu, [0.0, 0.0, 4500.0], 1e-8), "{enu:?}");
    }

    #[test]
    fn one_km_north_along_the_meridian() {
        // Meridional radius of curvature M = a (1 - e^2) / (1 - e^2 sin^2 lat)^1.5;
        // an arc of dphi = 1 km / M along the meridian is a chord with north
        // M_mid sin(dphi) and up -M_mid (1 - cos(dphi)) (M_mid at mid-arc), to
        // well below 0.1 mm over 1 km.
        for lat in [0.0_f64, 30.0, 45.0, 60.0] {
            let meridional = |lat: f64| {
                let s2 = lat.to_radians().sin().powi(2);
                WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2).powf(1.5)
            };
            let m = meridional(lat);
            let dphi = 1000.0 / m;
            let dlat = dphi.to_degrees();
            let enu = geodetic_to_enu([lat + dlat, 10.0, 0.0], [lat, 10.0, 0.0]);
            // The chord of the arc with the mid-arc radius, seen in the
            // tangent frame at the start.
            let mm = meridional(lat + dlat / 2.0);
            let north = mm * dphi.sin();
            let up = -mm * (1.0 - dphi.cos());
            assert!(enu[0].abs() < 1e-9, "{enu:?}");
            assert!(
                (enu[1] - north).abs() < 1e-4,
                "lat {lat}: {enu:?} vs {north}"
            );
            assert!((enu[2] - up).abs() < 1e-4, "lat {lat}: {enu:?} vs {up}");
            // At 45 deg, M = 6367381.8 m: the drop is about 7.85 cm.
            if lat == 45.0 {
                assert!((m - 6_367_381.8).abs() < 0.1, "M = {m}");
                assert!((enu[2] + 0.0785).abs() < 1e-3, "{enu:?}");
            }
        }
    }

    #[test]
    fn east_along_the_equator() {
        // On the equator, 0.01 deg of longitude is an arc a * 0.01 deg.
        let enu = geodetic_to_enu([0.0, 0.01, 0.0], [0.0, 0.0, 0.0]);
        let t = 0.01_f64.to_radians();
        assert!((enu[0] - WGS84_A * t.sin()).abs() < 1e-6, "{enu:?}");
        assert!(enu[1].abs() < 1e-9);
        assert!((enu[2] + WGS84_A * (1.0 - t.cos())).abs() < 1e-6, "{enu:?}");
    }

    #[test]
    fn known_ecef_inverse() {
        let g = ecef_to_geodetic([0.0, 0.0, 6_356_752.314_245 + 10.0]);
        assert!(
            (g[0] - 90.0).abs() < 1e-12 && (g[2] - 10.0).abs() < 1e-6,
            "{g:?}"
        );
        let g = ecef_to_geodetic([WGS84_A + 5.0, 0.0, 0.0]);
        assert!(close(g, [0.0, 0.0, 5.0], 1e-9), "{g:?}");
    }

    proptest! {
        #[test]
        fn enu_round_trip(
            lat0 in -89.0f64..89.0, lon0 in -180.0f64..180.0, h0 in -100.0f64..3000.0,
            e in -60_000.0f64..60_000.0, n in -60_000.0f64..60_000.0, u in -500.0f64..10_000.0,
        ) {
            let o = [lat0, lon0, h0];
            let g = enu_to_geodetic([e, n, u], o);
            let back = geodetic_to_enu(g, o);
            prop_assert!(close(back, [e, n, u], 1e-6), "{:?} vs {:?}", back, [e, n, u]);
            let ecef = geodetic_to_ecef(g);
            let g2 = ecef_to_geodetic(ecef);
            prop_assert!((g2[0] - g[0]).abs() < 1e-10 && (g2[2] - g[2]).abs() < 1e-6);
        }
    }
}
