# Sourced by scripts/sanitize.sh and scripts/fuzz.sh: configures the one sanitized build both use.
#   sanitized_build_dir                the directory (DIFFTOP_SANITIZE_BUILD_DIR, default <root>/build-sanitize)
#   configure_sanitized_build <root>   cmake -S <root> -B <dir>: -O1 -g, ASan + UBSan on every object; with
#                                      clang (the default, clang-14) also coverage and the fuzzers
#                                      (-DDIFFTOP_FUZZ=ON), with gcc (DIFFTOP_SANITIZE_CC=gcc
#                                      DIFFTOP_SANITIZE_CXX=g++) without them (-DDIFFTOP_SANITIZE=ON).
sanitized_build_dir() {
  echo "${DIFFTOP_SANITIZE_BUILD_DIR:-$1/build-sanitize}"
}

configure_sanitized_build() {
  local root="$1" build
  build="$(sanitized_build_dir "$root")"
  local cc="${DIFFTOP_SANITIZE_CC:-clang-14}" cxx="${DIFFTOP_SANITIZE_CXX:-clang++-14}"
  local mode=-DDIFFTOP_FUZZ=ON
  [[ "$("$cxx" --version)" == *clang* ]] || mode=-DDIFFTOP_SANITIZE=ON
  local launcher=()
  command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  mkdir -p "$build"
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" "$mode" -DDIFFTOP_BUILD_TESTS=ON -DDIFFTOP_BUILD_BENCH=OFF "${launcher[@]}" \
    > "$build/configure.log" || { cat "$build/configure.log" >&2; return 1; }
}

# Sanitizer settings of every process of both scripts. Leak checking is on: only the system libraries of
# scripts/sanitize.supp are exempt. allocator_may_return_null: an impossible allocation fails as it does
# without ASan (malloc returns null, operator new throws std::bad_alloc) instead of aborting: HDF5 asks for
# sizes read from a corrupt file (2^56 bytes) and handles the failure, while a std::bad_alloc escaping our
# code is still a finding (the fuzzers' -rss_limit_mb also stops any allocation over 2 GiB). With a report directory, every process (tests, workers) writes its
# reports to a file of its own there (log_path), so that a report of a child process is not lost.
#
# Leak checking: on for the fuzzers (what they run loads no GL), off for sanitize.sh (a report directory
# given). Every program that renders (the renderer's tests, `demos --obs rgb`, bench's videos) ends with
# LeakSanitizer reports of 112 bytes allocated by "<unknown module>": libglvnd dlopens Mesa's EGL driver
# and unloads it at exit, before the leak check, which turns the blocks its globals held into leaks that
# no suppression can name (with dlclose made a no-op they are reachable and nothing is reported).
export_sanitizer_options() {
  local root="$1" reports="${2:-}"
  local leaks=1
  [[ -z "$reports" ]] || leaks=0
  local asan="detect_leaks=$leaks:allocator_may_return_null=1:detect_stack_use_after_return=1:check_initialization_order=1:symbolize=1"
  local ubsan="print_stacktrace=1:halt_on_error=1"
  if [[ -n "$reports" ]]; then
    asan+=":log_path=$reports/asan"
    ubsan+=":log_path=$reports/ubsan"
  fi
  export ASAN_OPTIONS="$asan"
  export LSAN_OPTIONS="suppressions=$root/scripts/sanitize.supp:print_suppressions=0"
  export UBSAN_OPTIONS="$ubsan"
}
