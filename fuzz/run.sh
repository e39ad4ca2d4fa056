#!/usr/bin/env bash
# Runs each cargo-fuzz target (scenario, frame, serial) for SECONDS seconds
# (default 60) from the committed seed corpus, where a nightly toolchain and
# cargo-fuzz exist; says plainly what is missing and exits 2 where not.
# A crash leaves its input in fuzz/artifacts/TARGET/: make it a regression
# test (tests/inputs.rs or tests/serial.rs) before fixing it.
#
#   fuzz/run.sh [SECONDS] [TARGET...]
set -u
cd "$(dirname "$0")"
secs="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(scenario frame serial)

if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  echo "fuzz/run.sh: no nightly toolchain (cargo fuzz needs one): nothing fuzzed." >&2
  echo "  install: rustup toolchain install nightly" >&2
  exit 2
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  echo "fuzz/run.sh: cargo-fuzz is not installed: nothing fuzzed." >&2
  echo "  install: cargo install cargo-fuzz" >&2
  exit 2
fi

status=0
for t in "${targets[@]}"; do
  # A scratch copy of the seeds: libFuzzer adds what it finds to the first
  # corpus directory, and the committed corpus stays small.
  work="../target/fuzz-corpus/$t"
  mkdir -p "$work"
  cp -n corpus/"$t"/* "$work"/ 2>/dev/null || true
  echo "fuzz/run.sh: $t for ${secs} s"
  if CARGO_TARGET_DIR=../target/fuzz cargo +nightly fuzz run "$t" "$work" -- -max_total_time="$secs" -max_len=4096 -timeout=10 -rss_limit_mb=2048; then
    echo "fuzz/run.sh: $t: no finding in ${secs} s"
  else
    echo "fuzz/run.sh: $t: FINDING (input in fuzz/artifacts/$t/)" >&2
    status=1
  fi
done
exit $status
