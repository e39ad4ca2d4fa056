#!/usr/bin/env python3
"""Writes the committed seed corpus of the cargo-fuzz targets (fuzz/corpus/).

scenario/: the built-in scenarios. frame/ and serial/: a configuration frame
and a state frame of Case 1, taken from the recording `plant-sim mcu` writes
(RECORDING, default target/firmware/replay/case1.bin, layout:
shared::replay), and the same frames as serial-line bytes (shared::serial
version 3: header, body, session — the configuration's nonce for the
Config, then the run session a board takes after its first configuration
since boot —, SipHash-2-4 tag under FUZZ_KEY (the
SipHash paper's key 00 01 .. 0f, which the fuzz target and tests/inputs.rs
use too), CRC-32/ISO-HDLC, COBS between 0x00 delimiters).

    python3 fuzz/seeds.py [RECORDING]
"""
import pathlib, shutil, struct, sys, zlib

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
CONFIG_BYTES, STATE_BYTES, HEADER = 904, 120, 40


def cobs(data: bytes) -> bytes:
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out += bytes([255]) + block
                block = bytearray()
    out += bytes([len(block) + 1]) + block
    return bytes(out)


FUZZ_KEY = bytes(range(16))
M64 = (1 << 64) - 1


def siphash24(key: bytes, m: bytes) -> int:
    k0, k1 = struct.unpack("<QQ", key)
    v = [k0 ^ 0x736F6D6570736575, k1 ^ 0x646F72616E646F6D, k0 ^ 0x6C7967656E657261, k1 ^ 0x7465646279746573]

    def rotl(x, b):
        return ((x << b) | (x >> (64 - b))) & M64

    def rnd():
        v[0] = (v[0] + v[1]) & M64; v[1] = rotl(v[1], 13) ^ v[0]; v[0] = rotl(v[0], 32)
        v[2] = (v[2] + v[3]) & M64; v[3] = rotl(v[3], 16) ^ v[2]
        v[0] = (v[0] + v[3]) & M64; v[3] = rotl(v[3], 21) ^ v[0]
        v[2] = (v[2] + v[1]) & M64; v[1] = rotl(v[1], 17) ^ v[2]; v[2] = rotl(v[2], 32)

    tail = len(m) % 8
    words = [struct.unpack_from("<Q", m, i)[0] for i in range(0, len(m) - tail, 8)]
    words.append(int.from_bytes(m[len(m) - tail:], "little") | ((len(m) & 0xFF) << 56))
    for w in words:
        v[3] ^= w; rnd(); rnd(); v[0] ^= w
    v[2] ^= 0xFF
    for _ in range(4):
        rnd()
    return v[0] ^ v[1] ^ v[2] ^ v[3]


# SipHash paper, appendix A: key 00..0f, message 00..0e.
assert siphash24(FUZZ_KEY, bytes(range(15))) == 0xA129CA6149BE45E5


SERIAL_VERSION = 3  # shared::serial::SERIAL_VERSION


def tag(domain: int, session: int, data: bytes) -> int:
    """shared::auth::Key::tag: SipHash-2-4("odin-ftc" ‖ domain ‖ session LE ‖ data)."""
    return siphash24(FUZZ_KEY, b"odin-ftc" + bytes([domain]) + struct.pack("<Q", session) + data)


def run_session(p: int) -> int:
    """The board's run session after its first configuration since boot:
    Key::run_session(p, c) with c = Key::derived_nonce(p, 0) (domains 8 and 9)."""
    c = tag(9, p, struct.pack("<Q", 0)) or 1
    return tag(8, p, struct.pack("<Q", c))


def wire(kind: int, seq: int, body: bytes, session: int) -> bytes:
    p = bytes([SERIAL_VERSION, kind]) + struct.pack("<HI", len(body), seq) + body
    # shared::auth: SipHash-2-4("odin-ftc" ‖ domain 6 (serial) ‖ session ‖ header ‖ body)
    tag = siphash24(FUZZ_KEY, b"odin-ftc" + bytes([6]) + struct.pack("<Q", session) + p)
    p += struct.pack("<QQ", session, tag)
    p += struct.pack("<I", zlib.crc32(p))  # CRC-32/ISO-HDLC
    return b"\0" + cobs(p) + b"\0"


def main() -> None:
    rec = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "target/firmware/replay/case1.bin"
    b = rec.read_bytes()
    assert b[:8] == b"ODINRPL1", f"{rec}: not a recording"
    n_cfg, n_state = struct.unpack_from("<II", b, 20)
    assert (n_cfg, n_state) == (CONFIG_BYTES, STATE_BYTES), f"{rec}: frame sizes {n_cfg}, {n_state}"
    cfg = b[HEADER:HEADER + CONFIG_BYTES]
    st = b[HEADER + CONFIG_BYTES:HEADER + CONFIG_BYTES + STATE_BYTES]
    for name in ("case1", "case2", "case3"):
        shutil.copy(ROOT / f"sim/scenarios/{name}.toml", HERE / f"corpus/scenario/{name}.toml")
    (HERE / "corpus/frame/config-case1.bin").write_bytes(cfg)
    (HERE / "corpus/frame/state-case1.bin").write_bytes(st + bytes(CONFIG_BYTES - STATE_BYTES))
    # The serial State body: seq u64, flags u32, eta, nu (the frame's fields after version/flags).
    version, flags, seq, _sent = struct.unpack_from("<IIQQ", st, 0)
    state_body = struct.pack("<QI", seq, 0) + st[24:24 + 96]
    nonce = struct.unpack_from("<Q", cfg, 24)[0]  # after six u32 (version … precision)
    (HERE / "corpus/serial/config-state.bin").write_bytes(
        wire(1, 0, cfg, nonce) + wire(3, 1, state_body, run_session(nonce)) + wire(5, 2, b"", run_session(nonce)))
    print(f"seeds from {rec}: {len(list(HERE.glob('corpus/*/*')))} files")


if __name__ == "__main__":
    main()
