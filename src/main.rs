//! The `mrrcal` binary.

fn main() {
    keep_freed_memory();
    std::process::exit(mrrcal::cli::main());
}

/// glibc's malloc serves blocks from 128 KiB up by `mmap` and gives freed memory back to
/// the system, so every Jacobian, QR copy and residual vector of a large problem comes
/// back as fresh pages that the kernel zeroes on first touch: at 18 parameters × 30 000
/// rows, 38 % of `calibrate`'s time was page faults (`perf`). Blocks up to 32 MiB (glibc's
/// largest mmap threshold) now come from the heap, and the heap is not trimmed, so the
/// process reuses its memory (peak size unchanged): 12 % less wall time there, 16 % less
/// in the solve (docs/performance.md). Numbers are untouched. Other platforms keep their
/// allocator's defaults.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called before any thread
    // exists, and a refused value (return 0) leaves glibc's default in place.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}
