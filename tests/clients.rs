//! Issue 21 item 1: the reference clients close a lock-step Case 1 run
//! against the real `plant-sim serve`. `clients/python/odin_client.py` is
//! standard-library Python written from docs/protocol.md alone (frames,
//! FNV-1a, SipHash-2-4 seal, fresh handshake) with a simple PD law; the
//! run's JSON names it by its build string.

use odin_ftc::{key_file, plant_sim_bin, wait_with_timeout, workspace_root, TempDir};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

fn python_client_closes_case1(transport: &str) {
    let d = TempDir::new(&format!("client-py-{transport}"));
    let key = key_file(d.path(), "run.key");
    let out = d.path().join("out");
    let mut plant = Command::new(plant_sim_bin())
        .args(["serve", "--transport", transport, "--scenario", "case1", "--json", "--connect-timeout-s", "30", "--key-file"])
        .arg(&key)
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The controller command serve prints names the address.
    let err = plant.stderr.take().unwrap();
    let mut lines = BufReader::new(err).lines();
    let addr = loop {
        let l = lines.next().expect("serve ended before printing the controller command").unwrap();
        if let Some(i) = l.find("--connect ") {
            break l[i + 10..].split_whitespace().next().unwrap().to_string();
        }
    };
    std::thread::spawn(move || for _ in lines {});
    let client = Command::new("python3")
        .arg(workspace_root().join("clients/python/odin_client.py"))
        .args(["--transport", transport, "--connect", &addr, "--key-file"])
        .arg(&key)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let (o, _) = wait_with_timeout(plant, Duration::from_secs(120));
    let cerr = String::from_utf8_lossy(&client.stderr);
    assert!(client.status.success(), "{transport}: the client failed: {cerr}");
    assert!(o.status.success(), "{transport}: serve: {:?}; client: {cerr}", o.status);
    assert!(cerr.contains("12000 commands sent"), "{transport}: {cerr}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(j["completed"], true, "{transport}: {j}");
    assert_eq!(j["samples"], 12000, "{transport}");
    assert_eq!(j["controller_build"], "odin_client.py 1", "{transport}");
    assert_eq!((j["foreign_frames"].as_u64(), j["deadline_misses"].as_u64()), (Some(0), Some(0)), "{transport}: {j}");
    // The example PD law tracks (loosely): the vehicle stays near the spiral.
    let final_m = j["final_distance_error_m"].as_f64().unwrap();
    assert!(final_m < 1.0, "{transport}: final distance error {final_m} m");
}

#[test]
fn the_python_client_closes_case1_over_udp() {
    python_client_closes_case1("udp");
}

#[test]
fn the_python_client_closes_case1_over_unix_sockets() {
    python_client_closes_case1("uds");
}
