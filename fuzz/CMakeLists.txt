# libFuzzer harnesses (DIFFTOP_FUZZ=ON, clang): one executable per reader, fuzz_<name>, with its seed
# corpus in fuzz/corpus/<name>/. scripts/fuzz.sh builds and runs them.
set(DIFFTOP_FUZZERS
  task_config difftop::tasks
  policy_config difftop::apps
  demo_file difftop::core
  checkpoint difftop::apps
  json difftop::core
)
list(LENGTH DIFFTOP_FUZZERS n)
math(EXPR last "${n} - 1")
foreach(i RANGE 0 ${last} 2)
  math(EXPR j "${i} + 1")
  list(GET DIFFTOP_FUZZERS ${i} name)
  list(GET DIFFTOP_FUZZERS ${j} lib)
  add_executable(fuzz_${name} ${name}_fuzzer.cc fuzz_util.cc)
  target_link_libraries(fuzz_${name} PRIVATE ${lib})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()
