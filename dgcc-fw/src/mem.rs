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

/// Current stack pointer.
#[inline(always)]
pub fn sp() -> usize {
    cortex_m::register::msp::read() as usize
}

/// Re-paints the unused stack (from the bottom up to `margin` bytes below
/// the current stack pointer) so that [`stack_used_below`] measures only
/// what runs after this call. Returns the stack pointer it measured from.
#[inline(never)]
pub fn repaint(margin: usize) -> usize {
    let sp0 = sp();
    let bottom = addr(&_stack_end);
    let mut p = bottom;
    while p + margin < sp0 {
        // SAFETY: word-aligned addresses in the stack region strictly below
        // the live stack pointer (minus a margin covering this function's
        // own frame): no live data is stored there (no interrupts run).
        unsafe { core::ptr::write_volatile(p as *mut u32, STACK_PAINT_VALUE) };
        p += 4;
    }
    sp0
}

/// Bytes of stack used below `sp0` (a value returned by [`repaint`]) since
/// that call: from `sp0` down to the lowest overwritten word.
pub fn stack_used_below(sp0: usize) -> usize {
    let bottom = addr(&_stack_end);
    let mut p = bottom;
    while p < sp0 {
        // SAFETY: as in `stack_high_water`: aligned, below the live stack.
        let w = unsafe { core::ptr::read_volatile(p as *const u32) };
        if w != STACK_PAINT_VALUE {
            break;
        }
        p += 4;
    }
    sp0.saturating_sub(p)
}
