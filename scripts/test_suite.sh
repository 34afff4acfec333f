#!/usr/bin/env bash
# test_suite.sh PYTHON JOBS [PYTEST ARGS...]: `make test`'s main pytest run, in three parts.
#
#   1. everything not marked `serial` or `firmware`, on JOBS pytest-xdist workers
#      (`--dist loadfile`, with tests/conftest.py's scheduler: a file's tests on one worker,
#      so a module's fixtures and its order stay as they are, and the browser files in
#      JOBS/2 groups of one worker each, so one Chromium per group renders at a time; each
#      worker has its own OctoPrint server);
#   2. the `serial` tests alone: a 50-megapixel picture, slices at once and a server
#      stopped mid-slice, with the workers' memory measured;
#   3. the `firmware` tests, in one process: Marlin's simulator keeps both cores busy and
#      misses its timing when much else runs beside it.
#
# BESIDE_MAIN, when set, is a command run beside part 1 (the Makefile's default: the version
# runs, one at a time), waited for before part 2 (whose tests would measure beside it);
# BESIDE_FIRMWARE likewise beside part 3 (VERSIONS_BESIDE_FIRMWARE=yes).  Its failure fails
# the script, after the parts have run.
#
# JOBS 1 runs part 1 without xdist.  A `-m EXPR` among the arguments narrows both parts.  A part that the arguments leave empty (pytest's exit 5,
# e.g. `make test PYTEST_ARGS=tests/core`) is skipped; both empty is exit 5.  Each part
# prints its wall time.
set -uo pipefail

PYTHON=${1:?usage: test_suite.sh PYTHON JOBS [PYTEST ARGS...]}
JOBS=${2:?usage: test_suite.sh PYTHON JOBS [PYTEST ARGS...]}
shift 2
cd "$(dirname "$0")/.."

# A `-m EXPR` among the arguments narrows both parts: (EXPR) and each part's own selection.
args=() user=
while [ $# -gt 0 ]; do
    case $1 in
        -m) user=$2; shift 2 ;;
        -m*) user=${1#-m}; shift ;;
        *) args+=("$1"); shift ;;
    esac
done
with_user() { if [ -n "$user" ]; then echo "($user) and ($1)"; else echo "$1"; fi; }

parallel=()
if [ "$JOBS" -gt 1 ]; then
    parallel=(-n "$JOBS" --dist loadfile)
    # Browser files in JOBS/2 groups (tests/conftest.py), one Chromium rendering per group:
    # with more workers than cores most of them wait on OctoPrint and the slicing workers.
    export IMPRESSION_BROWSER_GROUPS=${IMPRESSION_BROWSER_GROUPS:-$((JOBS / 2))}
fi

run_part() {  # run_part NAME MARKERS [ARGS...]: sets $rc
    local name=$1 markers=$2 start
    shift 2
    start=$(date +%s)
    echo ">> pytest, $name"
    "$PYTHON" -m pytest -m "$markers" "$@"
    rc=$?
    echo ">> pytest, $name: exit $rc after $(( $(date +%s) - start )) s"
}

beside_rc=0
start_beside() {  # start_beside WHERE COMMAND: sets $beside
    beside=
    if [ -n "$2" ]; then
        echo ">> beside $1: $2"
        bash -c "$2" &
        beside=$!
    fi
}
wait_beside() {  # wait_beside WHERE: waits for $beside, sets $beside_rc when it failed
    local r
    if [ -n "$beside" ]; then
        wait "$beside"
        r=$?
        echo ">> beside $1: exit $r"
        if [ "$r" != 0 ]; then beside_rc=$r; fi
        beside=
    fi
}

start=$(date +%s)
start_beside "part 1" "${BESIDE_MAIN:-}"
run_part "part 1 of 3 ($JOBS workers)" "$(with_user "not serial and not firmware")" \
    "${parallel[@]}" "${args[@]}"
first=$rc
wait_beside "part 1"
echo ">> part 1 and what ran beside it: $(( $(date +%s) - start )) s"
if [ "$first" != 0 ] && [ "$first" != 5 ]; then
    exit "$first"
fi
run_part "part 2 of 3 (serial tests, alone)" "$(with_user "serial and not firmware")" "${args[@]}"
second=$rc
if [ "$second" != 0 ] && [ "$second" != 5 ]; then
    exit "$second"
fi
start_beside "the firmware tests" "${BESIDE_FIRMWARE:-}"
# The firmware tests are tests/firmware (its conftest marks them): with no arguments of the
# user's, part 3 collects that folder alone, not the whole suite again (6 s, was 11).
firmware_args=("${args[@]}")
if [ "${#args[@]}" = 0 ]; then firmware_args=(tests/firmware); fi
run_part "part 3 of 3 (firmware tests)" "$(with_user "firmware")" "${firmware_args[@]}"
third=$rc
wait_beside "the firmware tests"
if [ "$beside_rc" != 0 ]; then
    exit "$beside_rc"
fi
if [ "$first" = 5 ] && [ "$second" = 5 ] && [ "$third" = 5 ]; then
    exit 5
fi
if [ "$third" = 5 ]; then
    exit 0
fi
exit "$third"
