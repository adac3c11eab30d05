#!/usr/bin/env bash
# The README's test command: set up (with test requirements), then run every test.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh" --test
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
cd "$ROOT"
# Two workers, one per core: most tests wait on processes starting and finding each other,
# so the two share the machine well; each test has its own ROS_DOMAIN_ID and folders. Then,
# alone, the tests whose verdict depends on wall-clock timing (marker serial, pytest.ini).
# Exit status: the first phase's failure, else the second's (5, no test selected, counts as
# passed when the other phase ran tests).
set +e
python -m pytest -n 2 -m "not serial" "$@"
first=$?
python -m pytest -p no:xdist -m serial "$@"
second=$?
set -e
[ "$first" = 5 ] && [ "$second" != 5 ] && first=0
[ "$second" = 5 ] && [ "$first" != 5 ] && second=0
[ "$first" != 0 ] && exit "$first"
exit "$second"
