#!/usr/bin/env bash
# version_runs.sh VENV X.Y...: `make test`'s runs on the other Pythons the package claims and on
# its oldest dependencies (docs/ci.md), and with OCTOPRINT2_VENV on OctoPrint 2.0.
#
#   VENV/lower-bounds   Python 3.9, constraints/lower-bounds.txt (the oldest dependencies and
#                       the oldest OctoPrint the plugin loads in): the core suite, and a real
#                       OctoPrint start plus one slice over REST (tests/server)
#   VENV/pyX.Y          the newest X.Y given: the core suite and a real OctoPrint start plus
#                       one slice over REST; the others: a smoke run (the oldest, 3.9, is
#                       the lower-bounds run's Python, which runs the core suite already)
#   $OCTOPRINT2_VENV    (when set) OctoPrint 2.0: the server and browser suites
#
# The runs are independent processes, so they go two at a time (CI has 2 cores); each writes
# test-artifacts/versions/<name>.log, a failed run prints its log's tail, and the script fails
# when any run failed.  The venvs come from scripts/extra_venv.sh (Makefile: stamp per venv).
set -uo pipefail

VENV=${1:?usage: version_runs.sh VENV X.Y...}
shift
cd "$(dirname "$0")/.."
LOGS=test-artifacts/versions
mkdir -p "$LOGS"
JOBS=${VERSION_JOBS:-2}

# What catches version breakage: the libraries' APIs as the package calls them, not the
# main run's whole core suite again (the same Python code on other releases of the same
# libraries).  Every module imported (IMPORT_ALL below); whole jobs through the pipeline
# (SLIC, k-means, gamut mapping, cleanup, toolpaths, G-code in every dialect, OctoPrint's
# own analysis of it); the golden G-code files byte for byte and the simulator on them
# (OpenCV figures, Pillow pictures); the CLI in real subprocesses and its bad-input corpus
# (Pillow's decoders); and a test file per library call the pipeline does not reach: image
# decoding (Pillow), the photo measurement (OpenCV), the calibration refit and correction
# (scipy.optimize), the cleanup and smoothing (scikit-image, scipy.ndimage), centre lines
# (skimage.morphology), the mixing model (colour-science), spool suggestions, the intents'
# comparison, the fidelity figures (OpenCV) and the calibration prints; the core's doc
# examples; the architecture rules.  Every function of the package that calls scipy,
# scikit-image, OpenCV, colour-science or Pillow runs in these tests, except the
# large-image alpha reduction and the shell's calibration photo (docs/ci.md).
CORE=(tests/core/test_pipeline.py tests/core/test_gcode_writer.py tests/core/test_simulate.py
      tests/core/test_gcode_dialects.py tests/core/test_cli_convert.py tests/core/test_cli_plan.py
      tests/hardening/test_corpus_cli.py tests/core/test_image_io.py
      tests/core/test_measure_photo.py tests/core/test_calibration_refit.py
      tests/core/test_calibration_correction.py tests/core/test_image_cleanup.py
      tests/core/test_image_smooth.py tests/core/test_centreline.py tests/core/test_mixing.py
      tests/core/test_suggest.py tests/core/test_intent_compare.py tests/core/test_evaluate.py
      tests/core/test_calibration.py octoprint_impression/core
      tests/test_architecture.py)
SMOKE=(tests/core/test_pipeline.py tests/core/test_cli_convert.py tests/test_architecture.py)
IMPORT_ALL='import importlib, pkgutil, octoprint_impression as p
for m in pkgutil.walk_packages(p.__path__, "octoprint_impression."):
    if not m.name.endswith(".__main__"):
        importlib.import_module(m.name)'
# A real `octoprint serve` with the plugin, its settings over REST, and one slice + print.
# (test_plugin_loads' third test checks the harness's users and OctoPrint's own access rules,
# which differ between OctoPrint releases: OctoPrint 1.11.0 serves GET /api/settings to
# anonymous callers; it is left to the main run.)
SERVER=("tests/server/test_plugin_loads.py::test_plugin_is_enabled_in_plugin_manager"
        "tests/server/test_plugin_loads.py::test_plugin_settings_are_served"
        "tests/server/test_slicing.py::test_slice_a_photograph_and_print_it")
PYTEST=(-q -x -p no:cacheprovider -m "not browser" --timeout=300)
# Extra pytest arguments for every run (e.g. VERSION_PYTEST_ARGS="--deselect tests/x.py::t").
read -r -a extra <<<"${VERSION_PYTEST_ARGS:-}"
PYTEST+=("${extra[@]}")

# add NAME COMMAND COST: COST ranks the runs (OctoPrint 2.0 suites 4, core 3, OctoPrint start +
# slice 2, smoke 1) so the longest start first and the short ones fill the gaps: with two at
# a time, the last run to start is a short one.
names=() cmds=() costs=()
add() { names+=("$1"); cmds+=("$2"); costs+=("$3"); }
q() { printf '%q ' "$@"; }

lb=$VENV/lower-bounds/bin/python
add "lower bounds (Python 3.9, constraints/lower-bounds.txt): core" \
    "$(q "$lb" -c "$IMPORT_ALL") && $(q "$lb" -m pytest "${PYTEST[@]}" "${CORE[@]}")" 3
add "lower bounds (Python 3.9, OctoPrint 1.11.0): OctoPrint start + REST slice" \
    "$(q "$lb" -m pytest "${PYTEST[@]}" "${SERVER[@]}")" 2
if [ -n "${OCTOPRINT2_VENV:-}" ]; then
    # The server and browser suites on 2.0: every test that meets OctoPrint's code (the
    # plugin loading, its settings and their migration, the API, slicing, the delivery
    # guard, the calibration prints, the cancel restore, and every flow in Chromium).  Left
    # out: the three server files that never import OctoPrint (the worker protocol, the
    # preview cache, the job settings), which the main run covers.
    OP2_TESTS=(tests/server tests/browser
        --ignore=tests/server/test_worker.py
        --ignore=tests/server/test_preview_cache.py
        --ignore=tests/server/test_job_settings.py)
    add "OctoPrint 2.0 (constraints/octoprint-2.0.txt): server + browser suites" \
        "$(q "$OCTOPRINT2_VENV/bin/python" -m pytest -q -p no:cacheprovider --timeout=600 \
            -m "not serial" "${extra[@]}" "${OP2_TESTS[@]}")" 4
fi
versions=("$@")
for i in "${!versions[@]}"; do
    v=${versions[$i]}
    py=$VENV/py$v/bin/python
    if [ "$i" = $((${#versions[@]} - 1)) ]; then
        add "Python $v: core" \
            "$(q "$py" -c "$IMPORT_ALL") && $(q "$py" -m pytest "${PYTEST[@]}" "${CORE[@]}")" 3
        add "Python $v: OctoPrint start + REST slice" \
            "$(q "$py" -m pytest "${PYTEST[@]}" "${SERVER[@]}")" 2
    else
        # The other Pythons: a smoke run (every module of the package imported, whole jobs
        # through the pipeline and the CLI, OctoPrint's analysis of them).  Breakage that
        # only they would show is unlikely: 3.9 runs the core suite in the lower-bounds run,
        # and 3.10 and 3.12 lie between it and the newest.
        add "Python $v: smoke" \
            "$(q "$py" -c "$IMPORT_ALL") && $(q "$py" -m pytest "${PYTEST[@]}" "${SMOKE[@]}")" 1
    fi
done

logs=() starts=()
failed=0
report() {  # report INDEX RC
    local i=$1 rc=$2 secs
    secs=$(( $(date +%s) - starts[$1] ))
    local summary
    summary=$(grep -E "^(=+ )?[0-9]+ (passed|failed|error)|(passed|failed|error).* in [0-9.]+s" "${logs[$i]}" | tail -1)
    if [ "$rc" = 0 ]; then
        printf '   ok    %4ss  %s: %s\n' "$secs" "${names[$i]}" "$summary"
    else
        failed=1
        printf '   FAIL  %4ss  %s (exit %s), log %s:\n' "$secs" "${names[$i]}" "$rc" "${logs[$i]}"
        tail -n 40 "${logs[$i]}" | sed 's/^/      /'
    fi
}

echo ">> version runs (${#names[@]}, $JOBS at a time; logs in $LOGS/)"
declare -A index_of=()
next=0 running=0
order=()  # indices into names, costliest first (stable within a cost)
for c in 4 3 2 1; do
    for i in "${!names[@]}"; do [ "${costs[$i]}" = "$c" ] && order+=("$i"); done
done
launch() {
    local i=${order[$next]} slug
    next=$((next + 1))
    slug=$(echo "${names[$i]}" | tr -c 'A-Za-z0-9.\n' '-' | tr -s '-' | cut -c1-60)
    logs[$i]=$LOGS/${slug%-}.log
    starts[$i]=$(date +%s)
    bash -c "${cmds[$i]}" >"${logs[$i]}" 2>&1 &
    index_of[$!]=$i
    running=$((running + 1))
}
while [ "$next" -lt "${#names[@]}" ] && [ "$running" -lt "$JOBS" ]; do launch; done
while [ "$running" -gt 0 ]; do
    wait -n -p done_pid
    rc=$?
    running=$((running - 1))
    report "${index_of[$done_pid]}" "$rc"
    if [ "$next" -lt "${#names[@]}" ]; then launch; fi
done
exit "$failed"
