//! dgcc firmware for the emulated Cortex-M4F (QEMU mps2-an386).
//!
//! Runs the workload (a placeholder until dgcc-core's API lands), then
//! prints its cost, stack high-water mark and static RAM, and exits through
//! semihosting with the workload's exit code. The output line format is
//! documented in README.md.
#![no_std]
#![no_main]

mod mem;
mod meter;
mod workload;

use cortex_m_rt::{ExceptionFrame, entry, exception};
use semihosting::{println, process};

/// Exit codes besides the workload's own (0 ok, 2 numerical failure).
const EXIT_HARDFAULT: i32 = 3;
const EXIT_UNEXPECTED_IRQ: i32 = 4;
const EXIT_PANIC: i32 = 101;

#[entry]
fn main() -> ! {
    let cp = cortex_m::Peripherals::take().expect("peripherals taken once");
    let mut meter = meter::Meter::new(cp.SYST);

    for (id, name) in meter::region::NAMES.iter().enumerate() {
        if !name.is_empty() {
            println!("REGION {} {}", id, name);
        }
    }
    println!(
        "CALIB {} {}",
        meter::region::CALIBRATION,
        meter::CALIBRATION_INSNS
    );
    meter::calibrate(&mut meter);
    selftest();
    let code = workload::run(&mut meter);
    meter.report(&meter::region::NAMES);

    println!("STACK {} {}", mem::stack_high_water(), mem::stack_size());
    let (data, bss, uninit) = mem::static_ram();
    println!("STATIC {} {} {}", data, bss, uninit);
    println!("DONE {}", code);
    process::exit(code)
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
