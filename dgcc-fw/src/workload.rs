//! PLACEHOLDER workload, to be replaced by the dgcc-core filter: per epoch,
//! an 18x18 f32 SPD matrix built deterministically (`predict`), its Cholesky
//! factorisation (`local_update`), a packed upper-triangle round trip through
//! bytes (`encode_decode`, 171 floats = 684 bytes as a covariance frame) and a
//! solve (`fusion`). Work matrices live in one struct, and each phase is
//! `#[inline(never)]`, so fat LTO cannot merge the temporaries into one huge
//! stack frame (toolchain.md).

use crate::meter::{Meter, region};
use nalgebra::{Cholesky, SMatrix, SVector};

pub const N: usize = 18;
pub const EPOCHS: u32 = 300;
const PACKED: usize = N * (N + 1) / 2;

type Mat = SMatrix<f32, N, N>;
type Vec = SVector<f32, N>;

/// Deterministic xorshift32; `uniform` gives f32 in [-1, 1).
struct Rng(u32);
impl Rng {
    fn next(&mut self) -> u32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }
    fn uniform(&mut self) -> f32 {
        (self.next() >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0
    }
}

struct Work {
    b: Mat,
    m: Mat,
    rhs: Vec,
    frame: [u8; 4 * PACKED],
}

#[inline(never)]
fn predict(w: &mut Work, rng: &mut Rng) {
    for v in w.b.iter_mut() {
        *v = rng.uniform();
    }
    for v in w.rhs.iter_mut() {
        *v = rng.uniform();
    }
    // M = B Bᵀ + N·I is symmetric positive definite.
    w.b.mul_to(&w.b.transpose(), &mut w.m);
    for i in 0..N {
        w.m[(i, i)] += N as f32;
    }
}

#[inline(never)]
fn local_update(m: Mat) -> Option<Cholesky<f32, nalgebra::Const<N>>> {
    Cholesky::new(m)
}

#[inline(never)]
fn encode_decode(w: &mut Work) {
    let mut k = 0;
    for j in 0..N {
        for i in 0..=j {
            w.frame[4 * k..4 * k + 4].copy_from_slice(&w.m[(i, j)].to_le_bytes());
            k += 1;
        }
    }
    let mut k = 0;
    for j in 0..N {
        for i in 0..=j {
            let mut b = [0u8; 4];
            b.copy_from_slice(&w.frame[4 * k..4 * k + 4]);
            let v = f32::from_le_bytes(b);
            w.m[(i, j)] = v;
            w.m[(j, i)] = v;
            k += 1;
        }
    }
}

#[inline(never)]
fn fusion(chol: &Cholesky<f32, nalgebra::Const<N>>, rhs: &Vec) -> Vec {
    chol.solve(rhs)
}

/// Runs all epochs, printing `EST <epoch> 0 <x0> <x1> <x2>` (hex f32 bits of
/// the first three solution components). Returns the exit code: 0, or 2 if a
/// factorisation failed or a residual was implausibly large.
pub fn run(meter: &mut Meter) -> i32 {
    let mut rng = Rng(0x2545_F491);
    let mut w = Work {
        b: Mat::zeros(),
        m: Mat::zeros(),
        rhs: Vec::zeros(),
        frame: [0; 4 * PACKED],
    };
    for epoch in 0..EPOCHS {
        let span = meter.begin(region::EPOCH);
        meter.measure(region::PREDICT, || predict(&mut w, &mut rng));
        let Some(chol) = meter.measure(region::LOCAL_UPDATE, || local_update(w.m)) else {
            semihosting::println!("ERROR cholesky failed at epoch {}", epoch);
            return 2;
        };
        meter.measure(region::ENCODE_DECODE, || encode_decode(&mut w));
        let x = meter.measure(region::FUSION, || fusion(&chol, &w.rhs));
        meter.end(span);

        // Outside the measured regions: sanity check and output.
        let residual = (w.m * x - w.rhs).amax();
        if residual.is_nan() || residual >= 1e-4 {
            semihosting::println!(
                "ERROR residual {:08x} at epoch {}",
                residual.to_bits(),
                epoch
            );
            return 2;
        }
        semihosting::println!(
            "EST {} 0 {:08x} {:08x} {:08x}",
            epoch,
            x[0].to_bits(),
            x[1].to_bits(),
            x[2].to_bits()
        );
    }
    0
}
