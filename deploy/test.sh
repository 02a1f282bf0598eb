#!/usr/bin/env bash
# The test command: installs what is missing, builds, and runs the test suite
# (everything except tests labelled `long`), then the sanitizer suites:
#   build-asan  AddressSanitizer + UndefinedBehaviorSanitizer, the same suite
#               but the learner's (single-threaded numerics, the slowest part
#               to build sanitized; CI's time limit, docs/BENCHMARKS.md)
#   build-tsan  ThreadSanitizer, the runtime tests (DIREX_TSAN_LABELS)
# DIREX_SANITIZERS picks them: 0 (none: the normal suite only, the default
# until the sanitized suites have passed end to end within CI's time limit,
# issue 11), 1 (both), asan, tsan. The normal suite includes the `lint` test
# (clang_format: every file as deploy/format.sh leaves it; run deploy/format.sh
# before committing). Extra arguments go to ctest for the normal suite
# and turn the sanitizers off unless DIREX_SANITIZERS is set, e.g.
# deploy/test.sh -R Demo, or -L long to run the long experiments. The fuzzers'
# short run (tests/fuzz/run.sh) follows the normal suite unless DIREX_FUZZ=0.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
build="${DIREX_BUILD_DIR:-$root/build}"
jobs="${DIREX_JOBS:-2}"
sanitizers="${DIREX_SANITIZERS:-0}"
case "$sanitizers" in
  0 | 1 | asan | tsan) ;;
  *) echo "test.sh: DIREX_SANITIZERS=$sanitizers: expected 0, 1, asan or tsan" >&2; exit 2 ;;
esac

bash "$here/build.sh" --with-test-tools
# npm packages of the independent MCAP readers (monitor tests only).
bash "$root/tests/monitor/js/install.sh" >/dev/null
# Shared-memory leftovers of earlier killed participants (specs/fastdds.md 8).
fastdds shm clean >/dev/null 2>&1 || true
status=0
stage() { echo "test.sh: $1 ($(date -u +%H:%M:%S) UTC)"; }
stage "normal suite"
if [[ $# -gt 0 ]]; then
  ctest --test-dir "$build" --output-on-failure -j2 "$@" || status=$?
else
  ctest --test-dir "$build" --output-on-failure -j2 -LE long || status=$?
fi

# Fuzzing (tests/fuzz/run.sh): the libFuzzer targets built with clang-14 and
# run DIREX_FUZZ_SECONDS (default 10) each; DIREX_FUZZ=0 skips it (the default
# when extra ctest arguments are given).
if [[ "${DIREX_FUZZ:-$([[ $# -gt 0 ]] && echo 0 || echo 1)}" == 1 ]]; then
  stage "fuzzing: build and ${DIREX_FUZZ_SECONDS:-10} s per target"
  DIREX_JOBS="$jobs" bash "$root/tests/fuzz/run.sh" --seconds "${DIREX_FUZZ_SECONDS:-10}" || status=$?
fi

# A sanitizer finding ends the process with an error, so it fails its test.
# new_delete_type_mismatch=0: Debian's Fast DDS 2.9 deletes its statistics
# reader and writer listeners (StatisticsReaderImpl, StatisticsWriterImpl)
# through a base of another size in ~RTPSReader / ~RTPSWriter, on every
# endpoint's deletion; that report is the library's, not ours.
export ASAN_OPTIONS="detect_leaks=1:new_delete_type_mismatch=0:print_summary=1"
export LSAN_OPTIONS="suppressions=$here/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export TSAN_OPTIONS="suppressions=$here/sanitizers/tsan.supp:halt_on_error=0:second_deadlock_stack=1"
sanitized_build() {  # DIR SANITIZE EXCLUDED_AREAS [TARGET ...]
  local dir="$1" sanitize="$2" excluded="$3"
  shift 3
  # -O1 and line tables only, cheaper to build than -O2 -g; the reports
  # still name file and line.
  cmake -S "$root" -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDIREX_SANITIZE="$sanitize" \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -UDIREX_AREAS \
    -DDIREX_EXCLUDE_AREAS="$excluded" >/dev/null
  if [[ $# -gt 0 ]]; then
    cmake --build "$dir" -j"$jobs" --target "$@"
  else
    cmake --build "$dir" -j"$jobs"
  fi
}
if [[ "$sanitizers" == 1 || "$sanitizers" == asan ]]; then
  stage "AddressSanitizer + UndefinedBehaviorSanitizer: build"
  sanitized_build "$root/build-asan" address,undefined learner
  stage "AddressSanitizer + UndefinedBehaviorSanitizer: suite"
  ctest --test-dir "$root/build-asan" --output-on-failure -j2 -LE 'long|lint' || status=$?
fi
if [[ "$sanitizers" == 1 || "$sanitizers" == tsan ]]; then
  # The runtime tests only: the integration tests still meet reports from
  # Fast DDS's shared-memory transport (SharedMemTransport::copy_to_shared_buffer,
  # memset in the library) that are not suppressed yet; run them with
  # DIREX_TSAN_LABELS='runtime|integration'.
  stage "ThreadSanitizer: build"
  sanitized_build "$root/build-tsan" thread "" tests_runtime tests_integration
  stage "ThreadSanitizer: ${DIREX_TSAN_LABELS:-runtime} tests"
  ctest --test-dir "$root/build-tsan" --output-on-failure -j2 -L "${DIREX_TSAN_LABELS:-runtime}" \
    -LE 'long|lint' || status=$?
fi
fastdds shm clean >/dev/null 2>&1 || true
stage "done, status $status"
exit $status
