#!/usr/bin/env bash
# Checks the reference commit REV out under target/ab-old (a detached git
# worktree) and renames its packages (kalman-old, models-rail-old,
# models-test-old) so that both builds link into one A/B binary.
set -euo pipefail
rev="${1:?usage: setup.sh REV}"
root="$(cd "$(dirname "$0")/../.." && pwd)"
old="$root/target/ab-old"
if [ -e "$old" ]; then git -C "$root" worktree remove --force "$old"; fi
git -C "$root" worktree add --detach "$old" "$rev"
sed -i 's|^kalman = { path = "crates/kalman" }|kalman = { path = "crates/kalman", package = "kalman-old" }|;
        s|^models-test = { path = "crates/models-test" }|models-test = { path = "crates/models-test", package = "models-test-old" }|;
        s|^models-rail = { path = "crates/models-rail" }|models-rail = { path = "crates/models-rail", package = "models-rail-old" }|' "$old/Cargo.toml"
sed -i '0,/^name = "kalman"/s//name = "kalman-old"/' "$old/crates/kalman/Cargo.toml"
sed -i '0,/^name = "models-rail"/s//name = "models-rail-old"/' "$old/crates/models-rail/Cargo.toml"
sed -i '0,/^name = "models-test"/s//name = "models-test-old"/' "$old/crates/models-test/Cargo.toml"
cp "$root/Cargo.lock" "$root/benches/ab/Cargo.lock"
echo "reference build at $old; now: cd benches/ab && cargo bench --bench paired"
