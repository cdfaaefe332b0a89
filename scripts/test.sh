#!/usr/bin/env bash
# Run the tests: set the workspace up / rebuild (fast when nothing changed), then pytest.
# Extra arguments go to pytest; if one of them is a path, it replaces the default test/.
# --quick leaves out the tests that start ROS 2 nodes or an rclpy context and the long
# numerical runs (-m "not graph and not slow"); `-m "not graph"` runs every pure test.
# The tests run on two pytest-xdist workers (NASH_CL_TEST_WORKERS=0: in one process).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

args=()
for a in "$@"; do
    if [ "$a" = "--quick" ]; then args+=(-m "not graph and not slow"); else args+=("$a"); fi
done
set -- ${args[@]+"${args[@]}"}

bash scripts/setup.sh
set +u; . scripts/env.sh; set -u   # ROS/colcon setup files are not nounset-clean

paths=(test/)
for a in "$@"; do [ -e "${a%%::*}" ] && { paths=(); break; }; done
rc=0
# A temp base of our own: concurrent pytest runs would otherwise prune each other's
# /tmp/pytest-of-$USER directories.
basetemp="$(mktemp -d "${TMPDIR:-/tmp}/nash_cl_pytest.XXXXXX")"
# Both cores: the graph tests in order on one worker, the pure ones spread over both
# (test/conftest.py groups them). NASH_CL_TEST_WORKERS=0 runs everything in this process.
workers="${NASH_CL_TEST_WORKERS:-2}"
parallel=()
[ "$workers" = 0 ] || parallel=(-n "$workers" --dist loadgroup)
python -m pytest "${paths[@]}" -q --basetemp "$basetemp" ${parallel[@]+"${parallel[@]}"} "$@" || rc=$?
rm -rf "$basetemp"
[ "$rc" -ne 5 ] || echo "test.sh: pytest collected no tests (exit 5), counted as a failure" >&2
exit "$rc"
