//! Issue 20 item 8, `/dev/shm`: another local user cannot stop this user's
//! iceoryx2 runs with one file, and a full `/dev/shm` is exit 14
//! (`SHM_EXHAUSTED`) naming it and the bytes needed — never SIGBUS.
//!
//! Every case runs the real `plant-sim hil --transport iceoryx2` (and
//! `jitter`) in a private mount namespace with a tmpfs of its own on
//! `/dev/shm` (`unshare --mount --propagation private`), so nothing here
//! touches the machine's `/dev/shm`; another user is uid 1001 via
//! `setpriv`. Root only (as CI runs); skipped with a note otherwise.

use odin_ftc::{controller_bin, plant_sim_bin, TempDir};
use std::process::{Command, Output, Stdio};

const SHM_EXHAUSTED: i32 = 14;

fn root() -> bool {
    if link::root::uid() != 0 {
        eprintln!("skipped: a private mount namespace and another user need root");
        return false;
    }
    true
}

/// Runs `sh -c script "$0"=plant-sim args…` in a private mount namespace
/// whose `/dev/shm` is a fresh tmpfs of `size` (the script mounts it first).
fn in_private_shm(size: &str, script: &str, args: &[&str]) -> Output {
    let full = format!("mount -t tmpfs -o size={size},mode=1777 tmpfs /dev/shm || exit 99\n{script}");
    Command::new("unshare")
        .args(["--mount", "--propagation", "private", "sh", "-c", &full])
        .arg(plant_sim_bin())
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run unshare")
}

fn hil_args(out: &std::path::Path) -> Vec<String> {
    let c = controller_bin();
    ["hil", "--scenario", "case1", "--duration-s", "0.2", "--transport", "iceoryx2", "--controller-bin", c.to_str().unwrap(), "--out", out.to_str().unwrap()]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The exit status of step `tag` (the script echoes `tag=$?`).
fn step(o: &Output, tag: &str) -> Option<i32> {
    String::from_utf8_lossy(&o.stdout).lines().find_map(|l| l.strip_prefix(&format!("{tag}=")).and_then(|v| v.trim().parse().ok()))
}

/// The measurement: uid 1001 runs `touch /dev/shm/odinftc_<uid>_x`;
/// `hil --transport iceoryx2` and `jitter` of this user still run (exit 0)
/// — the file is nothing iceoryx2 opens.
#[test]
fn another_users_file_under_our_prefix_does_not_stop_our_runs() {
    if !root() {
        return;
    }
    let d = TempDir::new("shm-foreign");
    let prefix = link::root::iox_prefix();
    let hil = hil_args(&d.join("hil"));
    let script = format!(
        "setpriv --reuid 1001 --regid 1001 --clear-groups touch /dev/shm/{prefix}x || exit 98\n\
         stat -c 'owner=%u' /dev/shm/{prefix}x\n\
         \"$0\" \"$@\" >/dev/null; echo hil=$?\n\
         \"$0\" jitter --duration-s 0.2 --wait busy --no-baselines --warmup-cycles 10 --controller-bin {} --out {} >/dev/null; echo jitter=$?\n\
         ls -l /dev/shm >&2",
        controller_bin().display(),
        d.join("jitter").display()
    );
    let args: Vec<&str> = hil.iter().map(String::as_str).collect();
    let o = in_private_shm("64m", &script, &args);
    let t = text(&o);
    eprintln!("{t}");
    assert!(t.contains("owner=1001"), "the foreign file was not made: {t}");
    assert_eq!(step(&o, "hil"), Some(0), "hil stopped by another user's file:\n{t}");
    assert_eq!(step(&o, "jitter"), Some(0), "jitter stopped by another user's file:\n{t}");
}

/// A file iceoryx2 does open by its name — its global management segment
/// — owned by another user is refused, and the advice printed works: with
/// `ODIN_FTC_ROOT` set to a directory of this user's the next run exits 0.
#[test]
fn a_foreign_global_management_segment_is_refused_with_advice_that_works() {
    if !root() {
        return;
    }
    let d = TempDir::new("shm-mgmt");
    let prefix = link::root::iox_prefix();
    let hil = hil_args(&d.join("hil"));
    // Short: iceoryx2 puts its event sockets under the root, and a socket
    // path has at most 108 bytes.
    let own = std::path::PathBuf::from(format!("/tmp/ofr-{}", std::process::id()));
    let script = format!(
        "\"$0\" \"$@\" >/dev/null; echo first=$?\n\
         for f in /dev/shm/{prefix}*_node.*.global_mgmt; do chown 1001:1001 \"$f\" && echo planted=\"$f\"; done\n\
         \"$0\" \"$@\" >/dev/null; echo second=$?\n\
         ODIN_FTC_ROOT={} \"$0\" \"$@\" >/dev/null; echo third=$?",
        own.display()
    );
    let args: Vec<&str> = hil.iter().map(String::as_str).collect();
    let o = in_private_shm("64m", &script, &args);
    let t = text(&o);
    eprintln!("{t}");
    assert_eq!(step(&o, "first"), Some(0), "{t}");
    assert!(t.contains("planted="), "no global management segment to plant: {t}");
    assert_ne!(step(&o, "second"), Some(0), "a run used another user's global management segment:\n{t}");
    assert!(t.contains("owned by uid 1001") && t.contains("ODIN_FTC_ROOT"), "the refusal names neither the owner nor the advice:\n{t}");
    let _ = std::fs::remove_dir_all(&own);
    assert_eq!(step(&o, "third"), Some(0), "the advice (ODIN_FTC_ROOT) did not help:\n{t}");
}

/// Runs `hil` with a `/dev/shm` of `size`; its exit code (None: killed by a
/// signal, as SIGBUS did), output, and whether metrics.json was written.
fn hil_in(size: &str) -> (Option<i32>, String) {
    let d = TempDir::new("shm-small");
    let hil = hil_args(&d.join("out"));
    let args: Vec<&str> = hil.iter().map(String::as_str).collect();
    let o = in_private_shm(size, "\"$0\" \"$@\"; rc=$?; echo rc=$rc; exit 0", &args);
    (step(&o, "rc"), text(&o))
}

/// The two sizes: 16 KiB (the plant died of SIGBUS, exit 135, no
/// message) and 64 KiB (the controller died of SIGBUS). Both are exit 14
/// naming /dev/shm and the bytes needed, the controller never dies.
#[test]
fn a_full_dev_shm_is_exit_14_naming_it_and_the_bytes() {
    if !root() {
        return;
    }
    for size in ["16k", "64k"] {
        let (rc, t) = hil_in(size);
        eprintln!("/dev/shm {size}: rc {rc:?}\n{t}");
        assert_eq!(rc, Some(SHM_EXHAUSTED), "/dev/shm of {size}: not exit 14:\n{t}");
        assert!(t.contains("/dev/shm") && t.contains("bytes needed"), "/dev/shm of {size}: the message names neither /dev/shm nor the bytes:\n{t}");
        assert!(!t.contains("Bus error") && !t.contains("controller died"), "/dev/shm of {size}: {t}");
    }
}

/// No size of `/dev/shm` gives a signal: from 16 KiB up to what a run
/// needs, every run ends with 0 or 14; with room for the documented need
/// (`SHM_PLANT + SHM_CONTROLLER`, whole pages) it runs.
#[test]
fn no_dev_shm_size_gives_sigbus() {
    if !root() {
        return;
    }
    let need = link::ipc::SHM_PLANT + link::ipc::SHM_CONTROLLER;
    let mut seen = Vec::new();
    let mut kib = 16;
    while kib * 1024 < need + 64 * 1024 {
        let (rc, t) = hil_in(&format!("{kib}k"));
        assert!(matches!(rc, Some(0) | Some(SHM_EXHAUSTED)), "/dev/shm of {kib} KiB: rc {rc:?}:\n{t}");
        seen.push((kib, rc));
        kib += 16;
    }
    eprintln!("{seen:?}");
    let fits = need.div_ceil(4096) * 4 + 16;
    let (rc, t) = hil_in(&format!("{fits}k"));
    assert_eq!(rc, Some(0), "/dev/shm of {fits} KiB (the documented need {need} B + 16 KiB) did not run:\n{t}");
}

/// Issue 20: a controller that finds `/dev/shm` full after the plant made
/// its services (here a wrapper fills it, then execs the real controller,
/// which checks the room and exits 14) was reported by `hil` as "controller
/// died", exit 4. The plant now reports the controller's cause: exit 14.
#[test]
fn a_controller_that_finds_dev_shm_full_is_exit_14_not_a_death() {
    if !root() {
        return;
    }
    let d = TempDir::new("shm-ctl-full");
    let wrapper = d.join("controller");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\navail=$(df --output=avail -B1 /dev/shm | tail -n 1)\nfallocate -l $((avail - 4096)) /dev/shm/zz-filler || exit 97\nexec '{}' \"$@\"\n",
            controller_bin().display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&wrapper, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let mut args = hil_args(&d.join("out"));
    let at = args.iter().position(|a| a == "--controller-bin").unwrap();
    args[at + 1] = wrapper.to_str().unwrap().to_string();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = in_private_shm("512k", "\"$0\" \"$@\"; rc=$?; echo rc=$rc; exit 0", &args);
    let t = text(&o);
    assert_eq!(step(&o, "rc"), Some(SHM_EXHAUSTED), "not exit 14:\n{t}");
    assert!(t.contains("could not open the run's services") && !t.contains("controller died"), "{t}");
}
