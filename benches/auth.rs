//! Criterion benches of the frames' MAC and the candidates it was chosen
//! against, per frame as the link sends them (host side).
//!
//! `cargo bench --bench auth`
//!
//! | group | what |
//! |---|---|
//! | `mac/<frame>/siphash24` | `shared::auth::Key::tag_*`: SipHash-2-4, 128-bit key, over `to_bytes()` with the context, kind and session (what the link uses) |
//! | `mac/<frame>/hmac_sha256` | HMAC-SHA256 (`hmac` + `sha2`) over the same bytes |
//! | `mac/<frame>/blake3_keyed` | keyed BLAKE3 (`blake3::keyed_hash`, 256-bit key) over the same bytes |
//! | `mac/<frame>/verify_siphash24` | `Key::verify` (tag + comparison) on the receiving side |
//!
//! `<frame>` is `state` (120 bytes), `command` (144 bytes) or `config` (896 bytes).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hmac::{Hmac, Mac};
use shared::auth::{Domain, Key};
use shared::frame::{CommandFrame, ConfigFrame, StateFrame};
use std::time::Duration;

fn bytes_of(frame: &str) -> Vec<u8> {
    match frame {
        "state" => StateFrame::new(1234, [1.0, 1.0, -1.0, 0.17, 0.17, 0.70], [0.31, 0.12, 0.18, 0.21, 0.17, 0.19]).to_bytes().to_vec(),
        "command" => {
            let mut c = CommandFrame { version: 1, seq: 1234, ..Default::default() };
            c.u = [12.5, -3.0, 7.25, 0.5, 1.0, -1.5, 2.0, 3.0];
            c.to_bytes().to_vec()
        }
        _ => ConfigFrame::default().seal().to_bytes().to_vec(),
    }
}

fn macs(c: &mut Criterion) {
    let key = Key(*b"0123456789abcdef");
    let key32 = *b"0123456789abcdef0123456789abcdef";
    let session = 0x005e_ed0f_0d1a_u64;
    let mut g = c.benchmark_group("mac");
    for frame in ["state", "command", "config"] {
        let b = bytes_of(frame);
        let dom = match frame {
            "state" => Domain::State,
            "command" => Domain::Command,
            _ => Domain::Config,
        };
        g.bench_function(format!("{frame}/siphash24"), |bn| bn.iter(|| black_box(key.tag(dom, black_box(session), black_box(&b)))));
        let t = key.tag(dom, session, &b);
        g.bench_function(format!("{frame}/verify_siphash24"), |bn| bn.iter(|| black_box(key.verify(dom, black_box(session), black_box(&b), black_box(t)))));
        g.bench_function(format!("{frame}/hmac_sha256"), |bn| {
            bn.iter(|| {
                let mut m = <Hmac<sha2::Sha256> as Mac>::new_from_slice(black_box(&key.0)).expect("any key length");
                m.update(&session.to_le_bytes());
                m.update(black_box(&b));
                black_box(m.finalize().into_bytes())
            })
        });
        g.bench_function(format!("{frame}/blake3_keyed"), |bn| {
            bn.iter(|| {
                let mut h = blake3::Hasher::new_keyed(black_box(&key32));
                h.update(&session.to_le_bytes());
                h.update(black_box(&b));
                black_box(h.finalize())
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(1)).sample_size(30);
    targets = macs
}
criterion_main!(benches);
