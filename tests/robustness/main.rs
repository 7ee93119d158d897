//! Robustness of the parsers of untrusted input, with proptest: image files, presets,
//! calibration and cell files, OpenCV YAML, the MELFA R3 protocol (emulator and client), and the
//! vision pipeline on random images. Each target must answer `Ok` or an `Err` that names the
//! file (or field), never panic, return within a time limit, and keep the process's peak memory
//! bounded.
//!
//! The seed is fixed so a run is repeatable; `PROPTEST_RNG_SEED=<n>` and `PROPTEST_CASES=<n>`
//! explore further. Failures are not persisted to files: a failing case is printed, shrunk.
//!
//! One module per target: `images`, `files` (presets, rigs, cells), `yaml`, `protocol` and
//! `pipeline`. This root holds the harness they share (proptest configuration, scratch files,
//! the watchdog, the memory limit) and the inputs more than one of them uses.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod files;
mod images;
mod pipeline;
mod protocol;
mod yaml;

use coilpick::calib::StereoRig;
use coilpick::camera::MAX_IMAGE_SIDE_PX;
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};
use std::path::{Path, PathBuf};
use std::sync::LazyLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

// ---------------------------------------------------------------------------------------------
// Harness: configuration, scratch files, time and memory limits.

/// `cases` cases with a fixed seed, unless the environment asks for others; no regression files.
fn config(cases: u32) -> ProptestConfig {
    let base = ProptestConfig::default(); // carries PROPTEST_* from the environment
    ProptestConfig {
        cases: if std::env::var_os("PROPTEST_CASES").is_some() {
            base.cases
        } else {
            cases
        },
        rng_seed: if std::env::var_os("PROPTEST_RNG_SEED").is_some() {
            base.rng_seed
        } else {
            RngSeed::Fixed(0xC011_5EED)
        },
        failure_persistence: None,
        max_shrink_iters: 200,
        ..base
    }
}

/// A fresh scratch folder for one test of this process, under Cargo's `target/tmp`.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("robustness-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A new file name in `dir` (cases of one property never share a file).
fn fresh(dir: &Path, stem: &str, ext: &str) -> PathBuf {
    static N: AtomicU64 = AtomicU64::new(0);
    dir.join(format!(
        "{stem}-{}.{ext}",
        N.fetch_add(1, Ordering::Relaxed)
    ))
}

/// Runs `f` on a thread of its own and fails the test if it takes longer than `limit` (a hang);
/// a panic in `f` is the test's panic.
fn within<T: Send + 'static>(
    what: &str,
    limit: Duration,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    let worker = std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(limit) {
        Ok(v) => {
            let _ = worker.join();
            v
        }
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => match worker.join() {
            Err(panic) => std::panic::resume_unwind(panic),
            Ok(()) => unreachable!("the worker sends before it ends"),
        },
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
            panic!("{what}: no answer within {limit:?} (a hang)")
        }
    }
}

/// The process's peak resident memory, MiB (Linux; `None` elsewhere).
fn peak_rss_mib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024)
}

/// The whole test process (every test of this suite, in parallel) stays below this peak.
const PEAK_RSS_LIMIT_MIB: u64 = 3 * 1024;

fn assert_memory_bounded() {
    if let Some(peak) = peak_rss_mib() {
        assert!(
            peak < PEAK_RSS_LIMIT_MIB,
            "peak resident memory {peak} MiB (limit {PEAK_RSS_LIMIT_MIB} MiB)"
        );
    }
}

/// A loader's error names the file and either the parser's position or the field.
fn assert_names_file_and_place(message: &str, path: &Path) {
    assert!(
        message.starts_with(&path.display().to_string()),
        "error does not name the file {}: {message}",
        path.display()
    );
    assert!(
        message.contains("line ") || message.contains("field `"),
        "error names neither a position nor a field: {message}"
    );
}

// ---------------------------------------------------------------------------------------------
// Inputs more than one target uses.

/// Image widths and heights worth trying: the limits, powers of two, overflow bait.
fn side() -> impl Strategy<Value = u32> {
    prop_oneof![
        // 46341 squared overflows i32; 2^31 - 1 is PNG's largest side.
        prop::sample::select(vec![
            0u32,
            1,
            MAX_IMAGE_SIDE_PX,
            MAX_IMAGE_SIDE_PX + 1,
            46_341,
            65_535,
            65_536,
            1 << 24,
            0x7FFF_FFFF,
            0xFFFF_FFFF,
        ]),
        1u32..64,
        1u32..=20_000,
        any::<u32>(),
    ]
}

/// A number's replacement: JSON numbers of every kind and the non-JSON spellings of NaN and
/// infinity.
fn number_text() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "NaN",
            "nan",
            "Infinity",
            "-Infinity",
            "inf",
            "1e309",
            "-1e309",
            "1e308",
            "-1e308",
            "0",
            "-0.0",
            "-1",
            "1e-320",
            "4294967296",
            "18446744073709551616",
            "-9223372036854775809",
            "3.5",
            "1",
            "2",
        ])
        .prop_map(str::to_owned),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        (-1e4f64..1e4).prop_map(|v| format!("{v:?}")),
        (-20_000i64..20_000).prop_map(|v| v.to_string()),
    ]
}

/// Byte spans of the numbers of a YAML text or a protocol line (not the digit of a key such as
/// `M1`).
fn yaml_number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        // Not inside a key such as `M1`.
        if starts && (i == 0 || !b[i - 1].is_ascii_alphabetic()) {
            let start = i;
            while i < b.len() && matches!(b[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E') {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// A file of the repository, as text.
fn manifest_file(relative: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)).unwrap()
}

/// The presets shipped in `presets/`: mutated by `files`, run by `pipeline`.
static PRESETS: LazyLock<Vec<String>> = LazyLock::new(|| {
    [
        "presets/paper-spring.json",
        "presets/paper-spring-sim.json",
        "presets/paper-spring-sim-weighted.json",
    ]
    .iter()
    .map(|p| manifest_file(p))
    .collect()
});

/// The paper's rig rectified once, for the presets' pipelines.
static PAPER_RIG: LazyLock<StereoRig> = LazyLock::new(StereoRig::paper_env_a);
