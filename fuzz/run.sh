#!/usr/bin/env bash
# Bounded fuzzing of every target (CI runs it; so can anyone): SECONDS per target (default 20),
# on the stable toolchain with `--sanitizer none` (libFuzzer's coverage guidance, Rust's own
# checks; the address sanitizer needs nightly: `cargo +nightly fuzz run TARGET`). A crash fails
# the run and leaves its input in fuzz/artifacts/TARGET/; copy it to fuzz/regressions/TARGET/ so
# that `cargo test` runs it from then on (daemon/tests/fuzz_regressions.rs).
set -euo pipefail
cd "$(dirname "$0")"
seconds="${1:-20}"
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked --version 0.13.2
targets=$(cargo fuzz list)
cargo fuzz build --sanitizer none --release
failed=0
for t in $targets; do
    mkdir -p "corpus/$t"
    # New inputs go to a scratch corpus: the committed one stays the seeds and what was added
    # on purpose.
    scratch="$(mktemp -d)"
    echo "== fuzz $t for ${seconds}s"
    if ! cargo fuzz run --sanitizer none --release "$t" "$scratch" "corpus/$t" \
        -- -max_total_time="$seconds" -rss_limit_mb=2048 -print_final_stats=1 2>"$scratch.log"; then
        tail -40 "$scratch.log"
        for a in artifacts/"$t"/*; do
            [ -f "$a" ] && { echo "crash input $a:"; od -A x -t x1z -v "$a" | head -20; }
        done
        failed=1
    else
        grep -E "^stat::number_of_executed_units|^stat::new_units_added" "$scratch.log" | sed "s/^/  $t /"
    fi
    rm -rf "$scratch" "$scratch.log"
done
exit $failed
