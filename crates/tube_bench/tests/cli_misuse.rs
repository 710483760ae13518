//! The CLI misused (issue 25, class 8): a message and a non-zero exit code,
//! never a panic (101) or an abort (134), whatever the flags, the output
//! or the input.

use std::io::{Read, Write};
use std::process::{Command, Output, Stdio};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tube-bench"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Exit code 1, nothing on stdout, a one-line message naming `needle`, no panic.
fn assert_refused(out: &Output, args: &[&str], needle: &str) {
    let (o, e) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(1), "{args:?}: {e}");
    assert!(o.is_empty(), "{args:?} printed {o}");
    assert!(!e.contains("panicked"), "{args:?}: {e}");
    assert!(e.starts_with("tube-bench: error: "), "{args:?}: {e}");
    assert!(e.contains(needle), "{args:?}: {e} should name {needle}");
}

#[test]
fn out_of_range_flags_are_refused_up_front_naming_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        // Capacity overflow and an out-of-memory abort before.
        (
            &[
                "release",
                "--elements",
                "4",
                "--steps",
                "18446744073709551615",
            ],
            "--steps",
        ),
        (
            &["release", "--elements", "4", "--steps", "100000000000"],
            "--steps",
        ),
        (
            &["release", "--elements", "100000", "--steps", "100000"],
            "--steps",
        ),
        (
            &["release", "--elements", "2000000", "--steps", "1"],
            "--elements",
        ),
        (
            &["release", "--elements", "0", "--steps", "1"],
            "--elements",
        ),
        (
            &[
                "release",
                "--elements",
                "4",
                "--steps",
                "1",
                "--dt",
                "5e-324",
            ],
            "--dt",
        ),
        (
            &[
                "release",
                "--elements",
                "4",
                "--steps",
                "1",
                "--dt",
                "1e200",
            ],
            "--dt",
        ),
        // Panics before: an invalid rod, a remainder by zero.
        (&["cable", "--elements", "0"], "--elements"),
        (&["cable", "--elements", "1"], "--elements"),
        (&["cable", "--elements", "100000"], "--elements"),
        (&["cable", "--dt", "0"], "--dt"),
        (&["cable", "--dt=-1"], "--dt"),
        (&["cable", "--dt", "NaN"], "--dt"),
        (&["cable", "--dt", "inf"], "--dt"),
        (&["cable", "--dt", "1e-300"], "--dt"),
        (&["cable", "--dt", "5"], "--dt"),
        (&["cable", "--runs", "0"], "--runs"),
        (&["cable", "--runs", "100000"], "--runs"),
        (
            &["cable", "--elements", "65536", "--dt", "1e-5"],
            "--elements",
        ),
        // 100000 threads: a hang, then a panic when the system refuses one.
        (
            &["soak", "--threads", "100000", "--steps", "1"],
            "--threads",
        ),
        (&["soak", "--threads", "0", "--steps", "1"], "--threads"),
        (&["soak", "--steps", "18446744073709551615"], "--steps"),
        (&["cond", "--elements", "0"], "--elements"),
        (&["cond", "--elements", "100000000"], "--elements"),
        (&["cond", "--elements", "16,0"], "--elements"),
        (&["cond", "--iterations", "0"], "--iterations"),
        (
            &["cond", "--iterations", "18446744073709551615"],
            "--iterations",
        ),
        (
            &["cond", "--elements", "65536", "--iterations", "1000000"],
            "--iterations",
        ),
    ];
    for (args, flag) in cases {
        let out = bin().args(*args).output().expect("runs");
        assert_refused(&out, args, flag);
    }
    // A report directory that cannot be made: refused before measuring.
    let args = ["report", "--quick", "--out", "/dev/null/docs"];
    let out = bin().args(args).output().expect("runs");
    assert_refused(&out, &args, "--out /dev/null/docs");
    // The core's refusals of `release`, named by the flag the user wrote.
    for (extra, flag) in [
        (&["--dt=-1"][..], "--dt: "),
        (&["--a", "0.5"], "--a: "),
        (&["--b", "nan"], "--b: "),
        (&["--k", "0"], "--k: "),
        (&["--ell=-1"], "--ell: "),
        (&["--mu", "inf"], "--mu: "),
        (&["--m=-1"], "--m: "),
        (&["--length", "0"], "--length: "),
        (&["--beta1", "0.4"], "--beta1: "),
        (&["--beta2", "0.4"], "--beta2: "),
    ] {
        let mut args = vec!["release", "--elements", "4", "--steps", "1"];
        args.extend_from_slice(extra);
        let out = bin().args(&args).output().expect("runs");
        assert_refused(&out, &args, flag);
    }
}

#[test]
fn a_broken_pipe_exits_quietly_with_141() {
    // `tube-bench release --elements 4096 --steps 1 --json --dofs | head -c 10`:
    // the JSON is far larger than a pipe's buffer, so the write meets EPIPE.
    let mut child = bin()
        .args([
            "release",
            "--elements",
            "4096",
            "--steps",
            "1",
            "--json",
            "--dofs",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    let mut head = [0u8; 10];
    child.stdout.take().unwrap().read_exact(&mut head).unwrap();
    assert_eq!(&head, b"{\"elements");
    let out = child.wait_with_output().unwrap();
    // Quiet, and the status a shell shows for a tool SIGPIPE ended.
    assert_eq!(out.status.code(), Some(141), "{}", text(&out.stderr));
    assert_eq!(text(&out.stderr), "");
}

fn dev_full() -> Option<std::fs::File> {
    std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .ok()
}

#[test]
fn a_full_stdout_or_stderr_is_an_error_not_a_panic() {
    let Some(full) = dev_full() else { return };
    for args in [
        &["release", "--elements", "4", "--steps", "1", "--json"][..],
        &["--help"],
        &["--version"],
    ] {
        let out = bin()
            .args(args)
            .stdout(full.try_clone().unwrap())
            .output()
            .unwrap();
        let e = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains("No space left on device"), "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{args:?}: {e}");
    }
    // An error message with nowhere to go: still exit 1.
    let out = bin()
        .args(["release", "--elements", "0", "--steps", "1"])
        .stderr(full)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
}

fn asset(name: &str) -> String {
    format!("{}/../../assets/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tube-bench-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The release file with `damping: -0.5`: refused at 12:9.
fn bad_file(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(asset("paper_release.tube.ron")).unwrap();
    let bad = dir.join("bad.tube.ron");
    std::fs::write(&bad, text.replace("damping: 0.5,", "damping: -0.5,")).unwrap();
    bad
}

#[test]
fn stdin_is_read_once_and_keeps_its_error_positions() {
    let dir = scratch("stdin");
    let bad = bad_file(&dir);
    for (path, name) in [("-", "<stdin>"), ("/dev/stdin", "/dev/stdin")] {
        // From a file, and from a pipe (which cannot be read twice).
        let out = bin()
            .args(["run", path])
            .stdin(std::fs::File::open(&bad).unwrap())
            .output()
            .unwrap();
        assert_refused(&out, &[path], &format!("{name}:12:9: field `damping`"));
        let mut child = bin()
            .args(["run", path])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let text = std::fs::read(&bad).unwrap();
        child.stdin.take().unwrap().write_all(&text).unwrap();
        let out = child.wait_with_output().unwrap();
        assert_refused(&out, &[path], &format!("{name}:12:9: field `damping`"));
    }
    // A good file on stdin runs.
    let out = bin()
        .args(["run", "-", "--json"])
        .stdin(std::fs::File::open(asset("paper_release.tube.ron")).unwrap())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn endless_or_blocking_inputs_are_refused() {
    // /dev/zero passed the size check and read until memory ran out.
    let out = bin().args(["run", "/dev/zero"]).output().unwrap();
    assert_refused(&out, &["run", "/dev/zero"], "not a regular file");
    let out = bin()
        .args(["run", "-"])
        .stdin(std::fs::File::open("/dev/zero").unwrap())
        .output()
        .unwrap();
    assert_refused(&out, &["run", "-"], "at most 8388608");
    // A FIFO with no writer blocked at open, forever.
    let dir = scratch("fifo");
    let fifo = dir.join("f.tube.ron");
    if std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let out = bin().arg("run").arg(&fifo).output().unwrap();
        assert_refused(&out, &["run", "FIFO"], "not a regular file");
    }
    // A shell's process substitution (/dev/fd/N) is read.
    let bad = bad_file(&dir);
    if let Ok(out) = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "exec {} run <(cat {})",
            env!("CARGO_BIN_EXE_tube-bench"),
            bad.display()
        ))
        .output()
    {
        assert_refused(&out, &["run", "<(cat bad)"], ":12:9: field `damping`");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_cable_step_longer_than_its_sampling_period_runs() {
    // dt > 0.2 s made the sampling period round to 0: a remainder by zero.
    let out = bin()
        .args(["cable", "--elements", "2", "--dt", "0.5", "--runs", "1"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["runs"], 1);
}

#[test]
fn run_csv_streams_and_stops_quietly_at_a_broken_pipe() {
    // A long CSV (far more than a pipe holds) cut after 10 bytes: the
    // rows are written as they are made, so the first chunk after the cut
    // meets EPIPE and the run stops there, quietly.
    let dir = scratch("csv");
    let release = std::fs::read_to_string(asset("paper_release.tube.ron")).unwrap();
    let long = dir.join("long.tube.ron");
    std::fs::write(
        &long,
        release
            .replace("elements: 32,", "elements: 2,")
            .replace("steps: 1000, every: 20", "steps: 1000000, every: 1"),
    )
    .unwrap();
    let mut child = bin()
        .arg("run")
        .arg(&long)
        .arg("--csv")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut head = [0u8; 10];
    child.stdout.take().unwrap().read_exact(&mut head).unwrap();
    assert_eq!(&head, b"time,tip_x");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(141), "{}", text(&out.stderr));
    assert_eq!(text(&out.stderr), "");
    let _ = std::fs::remove_dir_all(&dir);
}
