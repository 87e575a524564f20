//! Memory use: stack high-water mark (cortex-m-rt `paint-stack` fills the
//! stack with 0xCCCC_CCCC before `main`) and static RAM from linker symbols.

use cortex_m_rt::STACK_PAINT_VALUE;

// Symbols defined by cortex-m-rt's link.x. Only their addresses are used.
unsafe extern "C" {
    safe static _stack_start: u32; // top of the stack (initial SP)
    safe static _stack_end: u32; // lowest stack address (end of .uninit)
    safe static __sdata: u32;
    safe static __edata: u32;
    safe static __sbss: u32;
    safe static __ebss: u32;
    safe static __suninit: u32;
    safe static __euninit: u32;
}

fn addr(sym: &'static u32) -> usize {
    sym as *const u32 as usize
}

/// Bytes of stack ever used: from the top down to the lowest word whose
/// paint was overwritten. Scans upward from the stack bottom and stops at the
/// first non-paint word, never past the current stack pointer.
pub fn stack_high_water() -> usize {
    let top = addr(&_stack_start);
    let bottom = addr(&_stack_end);
    let sp = cortex_m::register::msp::read() as usize;
    let mut p = bottom;
    while p < sp {
        // SAFETY: `p` is word-aligned (link.x asserts `_stack_end % 4 == 0`),
        // lies in RAM between the stack bottom and the live stack pointer,
        // and no Rust reference points into that unused stack area.
        let w = unsafe { core::ptr::read_volatile(p as *const u32) };
        if w != STACK_PAINT_VALUE {
            break;
        }
        p += 4;
    }
    top - p
}

/// Total stack region size in bytes (RAM above the statics).
pub fn stack_size() -> usize {
    addr(&_stack_start) - addr(&_stack_end)
}

/// (.data, .bss, .uninit) sizes in bytes.
pub fn static_ram() -> (usize, usize, usize) {
    (
        addr(&__edata) - addr(&__sdata),
        addr(&__ebss) - addr(&__sbss),
        addr(&__euninit) - addr(&__suninit),
    )
}
