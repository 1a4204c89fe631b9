#!/usr/bin/env bash
# Runs every fuzz target in fuzz/ for a bounded time, grows and minimises its corpus in
# fuzz/corpus/<target>/, and writes the numbers (execs/s, coverage, corpus size, crashes)
# to fuzz/RESULTS.md. docs/deployment.md, "Fuzzing and soak", explains the targets.
#
#   bash tools/fuzz.sh                      60 s per target, every target
#   bash tools/fuzz.sh --time 300 slcan_stream dds_sample
#   bash tools/fuzz.sh --no-merge --time 10 leave the corpus as it is (a smoke run)
#   bash tools/fuzz.sh --max-corpus 80      keep up to 80 found inputs per target (40)
#
# Needs Debian's clang-14 and libclang-rt-14-dev (libFuzzer, ASan, UBSan), installed here
# if missing, and PyPI's atheris in .venv for the scenario target. Builds in build/fuzz
# (its own directory: everything instrumented, clang), one compile job unless --jobs N.
# A crash stops that target only: its input is kept as fuzz/crashes/<target>/crash-<sha1>
# and listed in the results; reproduce with build/fuzz/fuzz/fuzz_<target> FILE.
set -euo pipefail

cd "$(dirname "$0")/.."
root=$(pwd)
seconds=60
jobs=1
merge=1
max_corpus=40
targets=()
all_targets=(robot_config camera_info mark_sidecar detector_image plan_wire slcan_stream odrive_ascii dds_sample scenario_yaml)
while [ $# -gt 0 ]; do
  case "$1" in
    --time) seconds=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --no-merge) merge=0; shift ;;
    --max-corpus) max_corpus=$2; shift 2 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")
for t in "${targets[@]}"; do
  [[ " ${all_targets[*]} " == *" $t "* ]] || { echo "fuzz.sh: no target $t (${all_targets[*]})" >&2; exit 2; }
done
case "$seconds" in ''|*[!0-9]*) echo "fuzz.sh: --time takes whole seconds" >&2; exit 2 ;; esac

say() { printf '\n== %s\n' "$*"; }

# 1. Tools: clang and compiler-rt (libFuzzer lives in libclang-rt-14-dev on Debian 12).
apt_pkgs=(clang-14 libclang-rt-14-dev llvm-14)
# shellcheck source=tools/apt_missing.sh
. "$root/tools/apt_missing.sh"
apt_install_missing "${apt_pkgs[@]}"
py="$root/.venv/bin/python"
if [[ " ${targets[*]} " == *" scenario_yaml "* ]]; then
  [ -x "$py" ] || { echo "fuzz.sh: no .venv: run bash tools/quickstart.sh install first" >&2; exit 2; }
  "$py" -c "import atheris" 2>/dev/null || { say "pip: atheris"; "$py" -m pip install -q atheris; }
fi

# 2. The instrumented build (C++ targets only).
build="$root/build/fuzz"
cxx_targets=()
for t in "${targets[@]}"; do [ "$t" = scenario_yaml ] || cxx_targets+=("fuzz_$t"); done
if [ ${#cxx_targets[@]} -gt 0 ]; then
  say "build: ${cxx_targets[*]} in $build (clang-14, ASan + UBSan + libFuzzer)"
  CC=clang-14 CXX=clang++-14 cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DFORMATION_BUILD_FUZZ=ON -DFORMATION_BUILD_PYTHON=OFF -DFORMATION_BUILD_TESTS=OFF \
    -DFORMATION_BUILD_BENCH=OFF >/dev/null
  cmake --build "$build" -j "$jobs" --target "${cxx_targets[@]}"
fi

# 3. Run each target, then merge what it found into the corpus, minimised.
work="$build/work"
mkdir -p "$work"
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:symbolize=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
rows=()
for t in "${targets[@]}"; do
  corpus="$root/fuzz/corpus/$t"
  crashes="$root/fuzz/crashes/$t"
  mkdir -p "$corpus" "$crashes" "$work/$t"
  if [ "$t" = scenario_yaml ]; then
    # An executable for libFuzzer's -merge, which runs argv[0] again as a command.
    wrapper="$work/scenario_yaml.sh"
    printf '#!/bin/sh\nexec "%s" "%s" "$@"\n' "$py" "$root/fuzz/scenario_yaml.py" >"$wrapper"
    chmod +x "$wrapper"
    export FUZZ_SCENARIO_EXE="$wrapper"
    cmd=("$wrapper")
    export PYTHONPATH="$root/python${PYTHONPATH:+:$PYTHONPATH}"
  else
    cmd=("$build/fuzz/fuzz_$t")
  fi
  say "fuzz: $t for ${seconds} s"
  log="$work/$t.log"
  rm -rf "$work/$t" && mkdir -p "$work/$t"
  set +e
  # The new inputs go to work/<t> first; the corpus is only read here.
  "${cmd[@]}" -max_total_time="$seconds" -print_final_stats=1 -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$crashes/" "$work/$t" "$corpus" >"$log" 2>&1
  rc=$?
  set -e
  tail -n 3 "$log" | sed 's/^/   /'
  # The last status line carries the coverage: "#N DONE cov: C ft: F corp: ..." (or the
  # last "pulse"/"NEW" line when the run was cut short by a crash).
  status=$(grep -E '^#[0-9]+' "$log" | tail -n 1 || true)
  cov=$(sed -nE 's/.* cov: ([0-9]+).*/\1/p' <<<"$status")
  ft=$(sed -nE 's/.* ft: ([0-9]+).*/\1/p' <<<"$status")
  execs=$(sed -nE 's/^stat::number_of_executed_units: *([0-9]+)/\1/p' "$log" | tail -n 1)
  eps=$(sed -nE 's/^stat::average_exec_per_sec: *([0-9]+)/\1/p' "$log" | tail -n 1)
  rss=$(sed -nE 's/^stat::peak_rss_mb: *([0-9]+)/\1/p' "$log" | tail -n 1)
  found=$(find "$crashes" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'oom-*' -o -name 'timeout-*' -o -name 'leak-*' \) | wc -l)
  if [ "$merge" = 1 ]; then
    # Minimise corpus + new inputs into a fresh directory (libFuzzer keeps the smallest
    # inputs that together reach every feature), then keep the hand-made seeds (seed_*)
    # and the reproducers of fixed defects (regress_*) by name, and replace the rest.
    merged="$work/$t.merged"
    rm -rf "$merged" && mkdir -p "$merged"
    "${cmd[@]}" -merge=1 -timeout=10 -rss_limit_mb=2048 "$merged" "$corpus" "$work/$t" >"$work/$t.merge.log" 2>&1 || true
    if [ -n "$(ls -A "$merged")" ]; then
      find "$corpus" -maxdepth 1 -type f ! -name 'seed_*' ! -name 'regress_*' -delete
      # At most --max-corpus found inputs, the smallest first: the corpus stays small
      # enough to keep in the repository and to replay in CI (a few features of the
      # largest inputs may be dropped; the run's own numbers are in the results).
      kept=0
      dups=0
      while IFS= read -r f; do
        [ "$kept" -lt "$max_corpus" ] || break
        dup=0
        for s in "$corpus"/seed_* "$corpus"/regress_*; do [ -f "$s" ] && cmp -s "$f" "$s" && { dup=1; break; }; done
        if [ $dup = 1 ]; then dups=$((dups + 1)); continue; fi
        cp "$f" "$corpus/"
        kept=$((kept + 1))
      done < <(find "$merged" -maxdepth 1 -type f -printf '%s %p\n' | sort -n | cut -d' ' -f2-)
      dropped=$(( $(find "$merged" -maxdepth 1 -type f | wc -l) - kept - dups ))
    fi
  fi
  files=$(find "$corpus" -maxdepth 1 -type f | wc -l)
  [ "$merge" = 1 ] || dropped=0
  bytes=$(du -sb "$corpus" | cut -f1)
  verdict=ok
  [ $rc -eq 0 ] || verdict="stopped (exit $rc)"
  rows+=("| $t | $seconds | ${execs:-?} | ${eps:-?} | ${cov:-?} | ${ft:-?} | ${rss:-?} | $files ($bytes B; ${dropped:-0} more found) | $found | $verdict |")
done

# 4. The results file (generated; do not edit by hand). Rows of targets not run this
# time are kept from the previous file.
results="$root/fuzz/RESULTS.md"
for t in "${all_targets[@]}"; do
  [[ " ${targets[*]} " == *" $t "* ]] && continue
  [ -f "$results" ] && old=$(grep -E "^\| $t \|" "$results" || true) && [ -n "$old" ] && rows+=("$old")
done
cpu=$(lscpu | sed -nE 's/^Model name: *//p' | head -n 1)
{
  echo "# Fuzzing results"
  echo
  echo "Generated by \`bash tools/fuzz.sh\` (the s column: seconds each target ran); do not edit."
  echo "Commit $(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo '?'), $(clang-14 --version | head -n 1),"
  echo "CPU: $cpu ($(nproc) cores, one fuzzing process at a time)."
  echo "\`cov\` is libFuzzer's count of covered edges in instrumented code, \`ft\` its features"
  echo "(edges with hit counts); Cyclone DDS, OpenCV and yaml-cpp are Debian builds, not"
  echo "instrumented, so their code counts in neither. Execs/s includes each input's checks."
  echo
  echo "| target | s | execs | execs/s | cov | ft | peak RSS [MB] | corpus kept (minimised; beyond --max-corpus) | crashes kept | run |"
  echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
  printf '%s\n' "${rows[@]}"
} >"$results"
say "results: $results"
cat "$results"
