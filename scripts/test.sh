#!/usr/bin/env bash
# Run the tests: set the workspace up / rebuild (fast when nothing changed), then pytest.
# Extra arguments go to pytest; if one of them is a path, it replaces the default test/.
# --quick leaves out the tests that start ROS 2 nodes or an rclpy context (-m "not graph").
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

args=()
for a in "$@"; do
    if [ "$a" = "--quick" ]; then args+=(-m "not graph"); else args+=("$a"); fi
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
python -m pytest "${paths[@]}" -q --basetemp "$basetemp" "$@" || rc=$?
rm -rf "$basetemp"
[ "$rc" -ne 5 ] || echo "test.sh: pytest collected no tests (exit 5), counted as a failure" >&2
exit "$rc"
