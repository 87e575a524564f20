//! Cost measurement of code regions, two independent ways at once:
//!
//! * **Markers** for the exact counter (`tools/qemu-icount-plugin`): the
//!   begin/end of region `id` is the reserved Thumb-2 hint `hint.w #(0x80 +
//!   2*id)` / `hint.w #(0x81 + 2*id)`, which executes as a NOP (1
//!   instruction) on QEMU and on real Cortex-M3/M4/M7/M33 parts. The plugin
//!   recognises them by encoding and prints `ICOUNT` lines at exit. On
//!   Thumb-1-only targets (M0/M0+/M23) the markers compile to nothing.
//! * **SysTick** on the core clock: under QEMU `-icount shift=0` (1 ns per
//!   instruction) one tick of the mps2-an386's 25 MHz clock is exactly 40
//!   instructions (an505: 20 MHz, 50; microbit: 16 MHz, 62.5), so ticks
//!   converted with [`TICK_PS`] approximate the instruction count to within
//!   one tick per reading. The counter is a free-running 24-bit down-counter without
//!   interrupts, so a single region must stay under 2^24 ticks (~671 M
//!   instructions); totals are summed in u64.

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;

/// SysTick period in picoseconds on the emulated board (= instructions per
/// tick times 1000 under `-icount shift=0`).
#[cfg(any(dgcc_board = "an386", dgcc_board = "an385"))]
pub const TICK_PS: u64 = 40_000;
#[cfg(dgcc_board = "an505")]
pub const TICK_PS: u64 = 50_000;
#[cfg(dgcc_board = "microbit")]
pub const TICK_PS: u64 = 62_500;

fn ticks_to_insns(ticks: u64) -> u64 {
    (ticks * TICK_PS + 500) / 1000
}

/// Number of region ids (markers exist for ids `0..MAX_REGIONS`; the icount
/// plugin counts ids 0..55).
pub const MAX_REGIONS: usize = 56;

/// Region ids: configuration `cfg` (0 = DGCC-AKF, L = 3; see `swarm.rs`)
/// phase `p` is id `PHASES * cfg + p`, so that every configuration of the
/// sweep gets its own exact counts from the plugin.
pub mod region {
    /// `Node::predict`.
    pub const PREDICT: usize = 0;
    /// `Node::update` (rows, adaptive recursion, Joseph update).
    pub const LOCAL_UPDATE: usize = 1;
    /// `Node::message`: the information-form message of the posterior.
    pub const MESSAGE: usize = 2;
    /// Wire frame encode (sender) and decode (receivers).
    pub const ENCODE_DECODE: usize = 3;
    /// `Node::fuse` (checks and Fast CI).
    pub const FUSION: usize = 4;
    /// Phases per configuration.
    pub const PHASES: usize = 5;
    pub const PHASE_NAMES: [&str; PHASES] = [
        "predict",
        "local_update",
        "message",
        "encode_decode",
        "fusion",
    ];
    /// Exactly `CALIBRATION_INSNS` instructions: checks the plugin and the 40/tick.
    pub const CALIBRATION: usize = 55;

    /// The id of phase `phase` of configuration `cfg`.
    pub const fn id(cfg: usize, phase: usize) -> usize {
        PHASES * cfg + phase
    }
}

/// Emits the hint with immediate `0x80 + code` for each listed code; the
/// `match` folds away when `code` is a constant after inlining.
macro_rules! hint_marker {
    ($code:expr; $($n:literal)*) => {
        match $code {
            $( $n => {
                #[cfg(not(thumb1_only))]
                // SAFETY: a reserved hint is architecturally a NOP: no
                // registers, flags or memory change. No `nomem` option, so
                // the compiler keeps memory accesses on their side of it.
                unsafe { core::arch::asm!("hint.w #{c}", c = const $n + 128, options(nostack, preserves_flags)) }
            } )*
            _ => {}
        }
    };
}

#[inline(always)]
fn marker(code: usize) {
    hint_marker!(code;
        0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107 108 109 110 111);
}

/// Marks the start of region `id` for the icount plugin (no SysTick reading).
#[inline(always)]
pub fn region_begin(id: usize) {
    marker(2 * id);
}

/// Marks the end of region `id` for the icount plugin (no SysTick reading).
#[inline(always)]
pub fn region_end(id: usize) {
    marker(2 * id + 1);
}

/// An open region (see [`Meter::begin`]).
#[derive(Debug)]
#[must_use = "close the region with Meter::end"]
pub struct Span {
    id: usize,
    t0: u32,
}

#[derive(Debug, Clone, Copy, Default)]
struct Stat {
    calls: u32,
    total: u64,
    min: u32,
    max: u32,
}

/// Owns SysTick and accumulates per-region tick counts.
pub struct Meter {
    /// Owned so that nothing else reconfigures SysTick while measuring.
    _syst: SYST,
    stats: [Stat; MAX_REGIONS],
}

impl Meter {
    /// Starts SysTick free-running on the core clock, reload 0xFF_FFFF, no
    /// interrupt (so measuring adds no exception entries to the counts).
    pub fn new(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.disable_interrupt();
        syst.enable_counter();
        Meter {
            _syst: syst,
            stats: [Stat::default(); MAX_REGIONS],
        }
    }

    #[inline(always)]
    fn now() -> u32 {
        SYST::get_current()
    }

    /// Opens region `id`: reads SysTick, then emits the begin marker.
    #[inline(always)]
    pub fn begin(&self, id: usize) -> Span {
        let t0 = Self::now();
        region_begin(id);
        Span { id, t0 }
    }

    /// Closes a region opened by [`Meter::begin`] and records its ticks.
    #[inline(always)]
    pub fn end(&mut self, span: Span) -> u32 {
        region_end(span.id);
        let t1 = Self::now();
        // Down-counter: elapsed = t0 - t1 modulo 2^24.
        let ticks = span.t0.wrapping_sub(t1) & 0x00FF_FFFF;
        let s = &mut self.stats[span.id];
        if s.calls == 0 || ticks < s.min {
            s.min = ticks;
        }
        s.max = s.max.max(ticks);
        s.calls += 1;
        s.total += u64::from(ticks);
        ticks_to_insns(u64::from(ticks)) as u32
    }

    /// Runs `f` as region `id` (`begin`, `f`, `end`). Regions may nest; an
    /// outer region includes the inner ones' markers and SysTick reads.
    #[inline(always)]
    pub fn measure<R>(&mut self, id: usize, f: impl FnOnce() -> R) -> R {
        self.measure_n(id, f).0
    }

    /// As [`Meter::measure`], also returning the SysTick estimate of the
    /// region's instructions.
    #[inline(always)]
    pub fn measure_n<R>(&mut self, id: usize, f: impl FnOnce() -> R) -> (R, u32) {
        let span = self.begin(id);
        let r = core::hint::black_box(f());
        let n = self.end(span);
        (r, n)
    }

    /// Prints `COST <id> <config>/<phase> <calls> <total> <min> <max>` (SysTick ticks
    /// converted to approximate instructions) for every region used.
    pub fn report(&self, name: impl Fn(usize) -> (&'static str, &'static str)) {
        for (id, s) in self.stats.iter().enumerate() {
            if s.calls == 0 {
                continue;
            }
            let (a, b) = name(id);
            semihosting::println!(
                "COST {} {}{}{} {} {} {} {}",
                id,
                a,
                if b.is_empty() { "" } else { "/" },
                b,
                s.calls,
                ticks_to_insns(s.total),
                ticks_to_insns(u64::from(s.min)),
                ticks_to_insns(u64::from(s.max))
            );
        }
    }
}

/// Length of the calibration region, in instructions: one `movs`, then
/// `CALIBRATION_LOOPS` iterations of 14 `nop` + `subs` + `bne`.
pub const CALIBRATION_INSNS: u32 = 1 + CALIBRATION_LOOPS * 16;
const CALIBRATION_LOOPS: u32 = 250;

/// Measures region `CALIBRATION`: exactly `CALIBRATION_INSNS` instructions,
/// so the plugin must report that number and the SysTick estimate must be
/// within a tick or two of it (its reads add a few instructions).
#[inline(never)]
pub fn calibrate(meter: &mut Meter) {
    meter.measure(region::CALIBRATION, || {
        // SAFETY: a counted loop on r0 (declared clobbered, as are the flags);
        // no memory access, no stack use.
        unsafe {
            core::arch::asm!(
                "movs r0, #{n}",
                "1:",
                ".rept 14",
                "nop",
                ".endr",
                "subs r0, r0, #1",
                "bne 1b",
                n = const CALIBRATION_LOOPS,
                out("r0") _,
                options(nomem, nostack),
            )
        }
    });
}
