//! dgcc firmware for the emulated Cortex-M4F (QEMU mps2-an386).
//!
//! Flies dgcc-core's DGCC-AKF (L = 3, B = 6, `f32`) over the slice embedded
//! in flash (`data/slice.bin`), printing every estimate and the cost of
//! every phase; with the `sweep` feature also the other seven algorithms,
//! dgcc-robust, and DGCC-AKF at L = 2 and 4. Then prints the sizes, stack high-water marks
//! and static RAM, and exits through semihosting with the exit code. The
//! output line format is documented in README.md.
#![no_std]
#![no_main]

mod link;
mod mem;
mod meter;
mod slice;
mod swarm;

use cortex_m_rt::{ExceptionFrame, entry, exception};
use semihosting::{println, process};

/// Exit codes besides the workload's own (0 ok, 2 numerical failure).
const EXIT_HARDFAULT: i32 = 3;
const EXIT_UNEXPECTED_IRQ: i32 = 4;
const EXIT_PANIC: i32 = 101;

/// The configurations, in run order; index = `Config::cfg`.
const CONFIGS: [swarm::Config; 11] = {
    use dgcc_core::Algorithm::*;
    const fn c(
        cfg: usize,
        algo: dgcc_core::Algorithm,
        uavs: usize,
        name: &'static str,
    ) -> swarm::Config {
        swarm::Config {
            cfg,
            algo,
            uavs,
            name,
        }
    }
    [
        c(0, DgccAkf, 3, "dgcc-akf@3"),
        c(1, SEkf, 3, "s-ekf@3"),
        c(2, DEkf, 3, "d-ekf@3"),
        c(3, DAkf, 3, "d-akf@3"),
        c(4, DccAkf, 3, "dcc-akf@3"),
        c(5, DgAkf, 3, "dg-akf@3"),
        c(6, Vbakf, 3, "vbakf@3"),
        c(7, MccEkf, 3, "mcc-ekf@3"),
        c(8, DgccAkf, 2, "dgcc-akf@2"),
        c(9, DgccAkf, 4, "dgcc-akf@4"),
        c(10, DgccRobust, 3, "dgcc-robust@3"),
    ]
};

fn region_name(id: usize) -> (&'static str, &'static str) {
    use meter::region;
    if id == region::CALIBRATION {
        return ("calibration", "");
    }
    match CONFIGS.get(id / region::PHASES) {
        Some(c) => (c.name, region::PHASE_NAMES[id % region::PHASES]),
        None => ("?", ""),
    }
}

/// Runs configuration `CFG` (a const so that the region markers fold).
fn run_config<const CFG: usize>(meter: &mut meter::Meter, slice: &slice::Slice) -> i32 {
    use dgcc_core::Algorithm;
    let c = &CONFIGS[CFG];
    println!("CONFIG {} {} {}", CFG, c.name, c.uavs);
    // dgcc-robust's fusion checks the received content itself (its
    // containment test's factorisation): raw slots, no receiver check.
    use dgcc_core::{Checked, Message};
    let r = match (c.algo, c.uavs) {
        (Algorithm::SEkf, _) => swarm::run_sekf::<CFG, 3>(meter, slice),
        (Algorithm::DgccRobust, 3) => {
            swarm::run::<CFG, 3, 18, 7, Message<f32, 18>>(meter, slice, c.algo, CFG == 0)
        }
        (Algorithm::DgccRobust, _) => Err(swarm::fail("dgcc-robust runs at L = 3 only", 0, 0)),
        (_, 2) => swarm::run::<CFG, 2, 12, 6, Checked<f32, 12>>(meter, slice, c.algo, false),
        (_, 4) => swarm::run::<CFG, 4, 24, 8, Checked<f32, 24>>(meter, slice, c.algo, false),
        _ => swarm::run::<CFG, 3, 18, 7, Checked<f32, 18>>(meter, slice, c.algo, CFG == 0),
    };
    match r {
        Ok(s) => {
            swarm::report(c, &s);
            0
        }
        Err(code) => code,
    }
}

#[entry]
fn main() -> ! {
    let cp = cortex_m::Peripherals::take().expect("peripherals taken once");
    let mut meter = meter::Meter::new(cp.SYST);

    let configs = if cfg!(feature = "sweep") {
        CONFIGS.len()
    } else {
        1
    };
    for id in 0..meter::MAX_REGIONS {
        if id / meter::region::PHASES < configs || id == meter::region::CALIBRATION {
            let (a, b) = region_name(id);
            println!(
                "REGION {} {}{}{}",
                id,
                a,
                if b.is_empty() { "" } else { "/" },
                b
            );
        }
    }
    println!(
        "CALIB {} {}",
        meter::region::CALIBRATION,
        meter::CALIBRATION_INSNS
    );
    meter::calibrate(&mut meter);
    selftest();
    print_sizes();
    let code = match slice::Slice::embedded() {
        Err(e) => {
            println!("ERROR slice {:?}", e);
            2
        }
        Ok(s) => {
            println!(
                "SLICE {} {} {} {}",
                s.epochs,
                s.uavs,
                s.stations,
                s.len_bytes()
            );
            run_all(&mut meter, &s)
        }
    };
    meter.report(region_name);

    println!("STACK {} {}", mem::stack_high_water(), mem::stack_size());
    let (data, bss, uninit) = mem::static_ram();
    println!("STATIC {} {} {}", data, bss, uninit);
    println!("DONE {}", code);
    process::exit(code)
}

fn run_all(meter: &mut meter::Meter, s: &slice::Slice) -> i32 {
    #[allow(unused_mut)]
    let mut code = run_config::<0>(meter, s);
    #[cfg(feature = "sweep")]
    for f in [
        run_config::<1>,
        run_config::<2>,
        run_config::<3>,
        run_config::<4>,
        run_config::<5>,
        run_config::<6>,
        run_config::<7>,
        run_config::<8>,
        run_config::<9>,
        run_config::<10>,
    ] {
        if code != 0 {
            break;
        }
        code = f(meter, s);
    }
    code
}

/// `SIZE <what> <bytes>`: the filter's RAM, per UAV and per message.
fn print_sizes() {
    use core::mem::size_of;
    println!("SIZE node {}", size_of::<dgcc_core::node!(f32, 3, 6)>());
    println!("SIZE message {}", size_of::<dgcc_core::message!(f32, 3)>());
    println!("SIZE frame-buffer {}", size_of::<link::Frame>());
    println!(
        "SIZE frame-max@3 {}",
        dgcc_core::wire::max_frame_len(4, 18, dgcc_core::wire::Auth::None)
    );
    println!(
        "SIZE receiver@3 {}",
        size_of::<dgcc_core::wire::Receiver<3>>()
    );
    println!(
        "SIZE node-sekf {}",
        size_of::<dgcc_core::node!(f32, 1, 6)>()
    );
    println!("SIZE node@2 {}", size_of::<dgcc_core::node!(f32, 2, 6)>());
    println!("SIZE node@4 {}", size_of::<dgcc_core::node!(f32, 4, 6)>());
}

/// Failure-path self-tests, compiled in only with their features.
fn selftest() {
    #[cfg(feature = "selftest-panic")]
    panic!("selftest-panic");
    #[cfg(feature = "selftest-fault")]
    {
        // SAFETY: deliberately faults: 0xF000_0000 is unmapped on mps2-an386
        // (a bus error, escalated to HardFault), which exits the firmware.
        let v = unsafe { core::ptr::read_volatile(0xF000_0000 as *const u32) };
        println!("selftest-fault: read {:#x}, no fault", v);
    }
}

#[exception]
unsafe fn HardFault(ef: &ExceptionFrame) -> ! {
    println!(
        "FAULT hardfault pc={:#010x} lr={:#010x} xpsr={:#010x}",
        ef.pc(),
        ef.lr(),
        ef.xpsr()
    );
    println!("DONE {}", EXIT_HARDFAULT);
    process::exit(EXIT_HARDFAULT)
}

#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    println!("FAULT unexpected exception {}", irqn);
    println!("DONE {}", EXIT_UNEXPECTED_IRQ);
    process::exit(EXIT_UNEXPECTED_IRQ)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    match info.location() {
        Some(l) => println!("PANIC {}:{}: {}", l.file(), l.line(), info.message()),
        None => println!("PANIC ?: {}", info.message()),
    }
    println!("DONE {}", EXIT_PANIC);
    process::exit(EXIT_PANIC)
}
