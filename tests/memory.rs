//! Long runs stream to the log: the peak memory of `simulate` does not grow with the number of
//! samples. Measured with getrusage(RUSAGE_CHILDREN) — the largest resident set of the waited-for
//! children — so this file holds a single test (no other child process runs beside it).

mod common;

use std::process::Command;

/// Peak resident set (KiB) of all children waited for so far.
fn children_max_rss_kib() -> i64 {
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `usage` is a valid, writable rusage for getrusage to fill.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) };
    assert_eq!(rc, 0);
    usage.ru_maxrss
}

/// Free bytes on the file system of `dir`.
fn free_bytes(dir: &std::path::Path) -> u64 {
    let c = std::ffi::CString::new(dir.to_str().unwrap()).unwrap();
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: a NUL-terminated path and a writable statvfs.
    let rc = unsafe { libc::statvfs(c.as_ptr(), &mut s) };
    if rc == 0 {
        s.f_bavail as u64 * s.f_frsize as u64
    } else {
        0
    }
}

/// 10⁴ and 10⁶ samples (10 s and 1000 s at 1 kHz, five topics each): the peak memory of the
/// second must stay within 30 % (and 20 MiB) of the first. Measured: 6.3 MiB and 7.0 MiB; the
/// decimated plot history (4000 rows) and the peak list are the only buffers that depend on
/// the run at all. The 10⁶-sample log is about 160 MB; the test needs 1 GB free to run.
#[test]
fn peak_memory_does_not_grow_with_the_duration() {
    let dir = std::env::temp_dir().join(format!("fluttersim-mem-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    if free_bytes(&dir) < 1 << 30 {
        eprintln!(
            "SKIPPED: less than 1 GB free in {} for the 160 MB log",
            dir.display()
        );
        return;
    }
    let mut peaks = Vec::new();
    for duration in ["10", "1000"] {
        let out = dir.join(format!("run_{duration}.mcap"));
        let status = Command::new(env!("CARGO_BIN_EXE_simulate"))
            .current_dir(common::repo_path(""))
            .args([
                "--speed",
                "15",
                "--duration",
                duration,
                "--dt",
                "1e-3",
                "--out",
                out.to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
        let size = std::fs::metadata(&out).unwrap().len();
        peaks.push(children_max_rss_kib());
        println!(
            "{duration} s at 1 kHz: peak RSS so far {} KiB, log {} KiB",
            peaks.last().unwrap(),
            size / 1024
        );
        std::fs::remove_file(&out).unwrap();
    }
    let (small, large) = (peaks[0] as f64, peaks[1] as f64);
    assert!(
        large <= (small * 1.3).max(small + 20.0 * 1024.0),
        "{small} KiB -> {large} KiB"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
