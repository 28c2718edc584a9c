#!/usr/bin/env bash
# The statistical sweeps kept out of the test command (and so out of CI) for their time: each is a
# test marked #[ignore = "... scripts/slow-tests.sh"], run here with the same profile as the suite.
# The sweeps over the shared stills need ../shared/data beside the checkout.
#
#   scripts/slow-tests.sh
set -euo pipefail
cd "$(dirname "$0")/.."
[ -f ../shared/data/stills/truth.json ] || { echo "slow-tests: ../shared/data is missing" >&2; exit 1; }
cargo test --profile bench --test led_sync -- --ignored
