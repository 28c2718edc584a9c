//! Region markers for the Cortex-A8 instruction counter (`scripts/arm-icount.sh`, the qemu plugin in
//! ../shared/tools): `write(-1, NULL, 0x1CE0)` starts a counted region, `0x1CE1` ends it. Both fail
//! harmlessly with EBADF on real hardware; on other architectures they compile to nothing. Used by
//! `bench` and `examples/view_cost.rs`.

#[cfg(target_arch = "arm")]
mod markers {
    unsafe extern "C" {
        fn write(fd: i32, buf: *const u8, n: usize) -> isize;
    }

    /// Starts a counted region.
    pub fn start() {
        // SAFETY: a write to an invalid fd with a null buffer; the kernel returns EBADF and reads nothing.
        unsafe { write(-1, std::ptr::null(), 0x1CE0) };
    }

    /// Ends a counted region.
    pub fn stop() {
        // SAFETY: as above.
        unsafe { write(-1, std::ptr::null(), 0x1CE1) };
    }
}

#[cfg(not(target_arch = "arm"))]
mod markers {
    /// Starts a counted region (nothing off ARM).
    pub fn start() {}

    /// Ends a counted region (nothing off ARM).
    pub fn stop() {}
}

pub use markers::{start, stop};
