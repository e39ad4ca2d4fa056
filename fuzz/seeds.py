#!/usr/bin/env python3
"""Writes the committed seed corpus of the cargo-fuzz targets (fuzz/corpus/).

scenario/: the built-in scenarios. frame/ and serial/: a configuration frame
and a state frame of Case 1, taken from the recording `plant-sim mcu` writes
(RECORDING, default controller/firmware/target/replay/case1.bin, layout:
shared::replay), and the same frames as serial-line bytes (shared::serial:
header, body, CRC-32/ISO-HDLC, COBS between 0x00 delimiters).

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


def wire(kind: int, seq: int, body: bytes) -> bytes:
    p = bytes([1, kind]) + struct.pack("<HI", len(body), seq) + body
    p += struct.pack("<I", zlib.crc32(p))  # CRC-32/ISO-HDLC
    return b"\0" + cobs(p) + b"\0"


def main() -> None:
    rec = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "controller/firmware/target/replay/case1.bin"
    b = rec.read_bytes()
    assert b[:8] == b"ODINRPL1", f"{rec}: not a recording"
    n_cfg, n_state = struct.unpack_from("<II", b, 20)
    assert (n_cfg, n_state) == (CONFIG_BYTES, STATE_BYTES), f"{rec}: frame sizes {n_cfg}, {n_state}"
    cfg = b[HEADER:HEADER + CONFIG_BYTES]
    st = b[HEADER + CONFIG_BYTES:HEADER + CONFIG_BYTES + STATE_BYTES]
    for name in ("case1", "case2", "case3"):
        shutil.copy(ROOT / f"plant-sim/scenarios/{name}.toml", HERE / f"corpus/scenario/{name}.toml")
    (HERE / "corpus/frame/config-case1.bin").write_bytes(cfg)
    (HERE / "corpus/frame/state-case1.bin").write_bytes(st + bytes(CONFIG_BYTES - STATE_BYTES))
    # The serial State body: seq u64, flags u32, eta, nu (the frame's fields after version/flags).
    version, flags, seq, _sent = struct.unpack_from("<IIQQ", st, 0)
    state_body = struct.pack("<QI", seq, 0) + st[24:24 + 96]
    (HERE / "corpus/serial/config-state.bin").write_bytes(wire(1, 0, cfg) + wire(3, 1, state_body) + wire(5, 2, b""))
    print(f"seeds from {rec}: {len(list(HERE.glob('corpus/*/*')))} files")


if __name__ == "__main__":
    main()
