#!/usr/bin/env bash
# Builds the libFuzzer targets with Debian's clang-14 (build-fuzz/, only the
# areas they need) and runs each on its seed corpus for a while:
#   tests/fuzz/run.sh                      # 10 s per target (the test command's short run)
#   tests/fuzz/run.sh --seconds 600 spec   # one target, 10 minutes
#   tests/fuzz/run.sh --build-only
# One target at a time, one process (-workers=0): the machine is shared. New
# inputs go to build-fuzz/corpus/<target>/ (the repo's tests/fuzz/corpus/ is
# only read); a crash leaves build-fuzz/crashes/<target>-crash-* and fails
# the script. A crash found becomes a regression test in the gtest suite
# (tests/fuzz/README.md).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
build="${DIREX_FUZZ_BUILD_DIR:-$root/build-fuzz}"
jobs="${DIREX_JOBS:-2}"
seconds=10
build_only=0
targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --build-only) build_only=1; shift ;;
    envelope | spec | mcap | model) targets+=("$1"); shift ;;
    *) echo "fuzz/run.sh: unknown argument '$1' (targets: envelope spec mcap model)" >&2; exit 2 ;;
  esac
done
[[ ${#targets[@]} -gt 0 ]] || targets=(envelope spec mcap model)

launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
start=$(date +%s)
# -O1 -g1: cheap to build, still file:line in reports.
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDIREX_FUZZ=ON \
  -DCMAKE_CXX_COMPILER=clang++-14 "${launcher[@]}" \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -UDIREX_AREAS >/dev/null
cmake --build "$build" -j"$jobs" --target fuzz_targets
echo "fuzz/run.sh: built in $(($(date +%s) - start)) s"
[[ $build_only == 0 ]] || exit 0

export ASAN_OPTIONS="detect_leaks=1:print_summary=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
status=0
mkdir -p "$build/crashes"
for t in "${targets[@]}"; do
  mkdir -p "$build/corpus/$t"
  echo "fuzz/run.sh: $t for $seconds s"
  # -rss_limit_mb: the model loader allocates matrices of the sizes it reads.
  if ! "$build/fuzz/fuzz_$t" -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=2048 \
    -timeout=10 -artifact_prefix="$build/crashes/$t-" "$build/corpus/$t" "$here/corpus/$t" \
    2>"$build/fuzz_$t.log"; then
    echo "fuzz/run.sh: $t FAILED; the input is in $build/crashes/, the log:" >&2
    tail -40 "$build/fuzz_$t.log" >&2
    status=1
  else
    grep -E "^stat::number_of_executed_units|^stat::new_units_added" "$build/fuzz_$t.log" |
      tr '\n' ' ' | sed "s/^/fuzz\/run.sh: $t: /"
    echo
  fi
done
echo "fuzz/run.sh: done in $(($(date +%s) - start)) s, status $status"
exit $status
