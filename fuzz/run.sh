#!/usr/bin/env bash
# Builds the fuzz targets once, then runs them one after the other on one
# core, each for SECONDS (default 620, just over the 10 minutes of issue 7),
# printing libFuzzer's final statistics, and exits non-zero if any target
# failed (a crash, a failed assertion, a timeout or an out-of-memory; CI
# runs it for 25 s per target, .ci/run). From the repository root:
#
#   bash fuzz/run.sh [SECONDS] [TARGET...]
#
# Only the stable toolchain is needed: RUSTC_BOOTSTRAP=1 lets cargo-fuzz
# pass its -Z flags to stable rustc, and `-s none` builds without a
# sanitizer (AddressSanitizer needs nightly's -Zsanitizer; the parsers are
# safe Rust, so coverage-guided search with Rust's own panics and overflow
# checks is what matters). `-a` turns debug assertions, and so integer
# overflow checks, on. Running the built binaries is what `cargo fuzz run`
# does after its build; doing it here builds once for all targets (with
# one compiler job) instead of before each. One libFuzzer process at a
# time, so one core.
set -euo pipefail
cd "$(dirname "$0")"
seconds="${1:-620}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(measurement_csv estimate_config_toml profile_points delta_r_table
             track_geometry_csv estimator_config_toml scenario_toml vehicle_toml)
fi
# FUZZ_NO_BUILD=1 runs the binaries as they are (after an earlier build);
# CARGO_BUILD_JOBS sets the compiler jobs of the build (default 1).
if [ -z "${FUZZ_NO_BUILD:-}" ]; then
    RUSTC_BOOTSTRAP=1 CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-1}" cargo fuzz build -s none -a
fi
bin=target/x86_64-unknown-linux-gnu/release
failed=()
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t" "artifacts/$t"
    echo "=== $t: ${seconds} s, start $(date -u +%FT%TZ)"
    # libFuzzer's own exit status decides (the grep only thins its output).
    set +e
    "$bin/$t" -artifact_prefix="artifacts/$t/" -max_total_time="$seconds" \
        -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        "corpus/$t" "seeds/$t" 2>&1 | grep -v -E '^#[0-9]+[[:space:]]+(NEW|REDUCE|pulse)'
    status=${PIPESTATUS[0]}
    set -e
    if [ "$status" -ne 0 ]; then
        echo "=== $t: FAILED with status $status (see fuzz/artifacts/$t)"
        failed+=("$t")
    fi
    echo "=== $t: end $(date -u +%FT%TZ), corpus $(ls "corpus/$t" | wc -l) files"
done
# Every target ran; the script fails if any of them did.
if [ ${#failed[@]} -ne 0 ]; then
    echo "=== fuzzing failed: ${failed[*]}"
    exit 1
fi
echo "=== fuzzing: ${#targets[@]} targets, no failure"
