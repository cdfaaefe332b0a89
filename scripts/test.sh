#!/usr/bin/env bash
# Run the tests: set the workspace up / rebuild (fast when nothing changed), then pytest.
# Extra arguments go to pytest; if one of them is a path, it replaces the default test/.
# --quick leaves out the tests that start ROS 2 nodes or an rclpy context and the long
# numerical runs (-m "not graph and not slow"); `-m "not graph"` runs every pure test,
# `-m realtime` the ones whose assertions depend on wall-clock timing.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

args=()
quick=0
for a in "$@"; do
    if [ "$a" = "--quick" ]; then quick=1; args+=(-m "not graph and not slow"); else args+=("$a"); fi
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
# The whole suite (no path, -m or -k given) in two parts: every test but the realtime ones on
# both cores (pytest-xdist, a file to a worker: the pure tests and the lockstep graph, which waits
# on messages, not on the clock), then the realtime tests one after another with the machine to
# themselves, as their deadlines need. NASH_CL_TEST_WORKERS=0 runs the first part in one process
# too; anything else given (--quick, a path, -m, -k) is one run (--quick on both cores).
workers="${NASH_CL_TEST_WORKERS:-2}"
parallel=()
[ "$workers" = 0 ] || parallel=(-n "$workers")
selecting=0
for a in "$@"; do case "$a" in -m|-k|-m*|-k*) selecting=1 ;; esac; done
[ ${#paths[@]} -gt 0 ] || selecting=1
if [ "$quick" = 1 ]; then
    python -m pytest "${paths[@]}" -q --basetemp "$basetemp" ${parallel[@]+"${parallel[@]}" --dist load} "$@" || rc=$?
elif [ "$selecting" = 1 ]; then
    python -m pytest "${paths[@]}" -q --basetemp "$basetemp" "$@" || rc=$?
else
    python -m pytest "${paths[@]}" -q --basetemp "$basetemp/main" -m "not realtime" ${parallel[@]+"${parallel[@]}" --dist loadfile} "$@" || rc=$?
    realtime_rc=0
    python -m pytest "${paths[@]}" -q --basetemp "$basetemp/realtime" -m realtime "$@" || realtime_rc=$?
    [ "$rc" -ne 0 ] && [ "$rc" -ne 5 ] || rc=$realtime_rc
fi
rm -rf "$basetemp"
[ "$rc" -ne 5 ] || echo "test.sh: pytest collected no tests (exit 5), counted as a failure" >&2
exit "$rc"
