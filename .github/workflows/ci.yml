# A thin call of .ci/run: everything CI does is in that script, so a run on
# GitHub and a run on a development machine are the same run.
name: ci
on:
  push:
  pull_request:
jobs:
  ci:
    runs-on: ubuntu-24.04
    timeout-minutes: 180
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - name: .ci/run
        run: sudo --preserve-env=PATH,CARGO_HOME,RUSTUP_HOME,CI .ci/run
