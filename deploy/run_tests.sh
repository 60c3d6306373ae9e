#!/usr/bin/env bash
# Every test, as CI runs it (.ci/run and the README call this): installs what is missing,
# then for each preset configures, builds and runs its tests: release (every test), asan
# (every test under AddressSanitizer + UndefinedBehaviorSanitizer, leaks checked) and tsan
# (the threaded and two-process tests under ThreadSanitizer). Which tests each sanitizer
# run covers, and why, is in CMakePresets.json and docs/reliability.md. Prints the time of
# each part. `bash deploy/run_tests.sh release` runs only the presets named.
set -euo pipefail
cd "$(dirname "$0")/.."

presets=("$@")
if ((${#presets[@]} == 0)); then presets=(release asan tsan); fi

timed() {
  local what=$1 start=$SECONDS
  shift
  "$@"
  echo "run_tests: $what: $((SECONDS - start)) s" >&2
}

timed "install_deps" bash deploy/install_deps.sh
for p in "${presets[@]}"; do
  timed "$p build" bash -c "cmake --preset $p && cmake --build --preset $p"
  # Under tsan, on one CPU: TBB then runs its loops on the calling thread alone. Debian's
  # TBB is not instrumented, so tsan cannot see its fork and join and would report every
  # task; our own threads and the processes still run side by side (docs/reliability.md).
  runner=()
  if [[ $p == tsan ]]; then runner=(taskset -c 0); fi
  timed "$p tests" "${runner[@]}" ctest --preset "$p" -j2
done
