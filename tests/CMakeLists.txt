# One test program per module, mirroring the sources (tests/<module>/<file>_test.cc). Files named
# *_learning_test.cc are longer, bounded learning checks: they build into difftop_<module>_learning_tests
# and carry the ctest label "learning" (everything else is labelled "unit"). Learning checks are end to end
# (record demonstrations, train, evaluate), so they also link the whole stack (difftop::apps).
set(DIFFTOP_TEST_LIBS
  core difftop::core
  perception difftop::perception
  envs difftop::envs
  tasks difftop::tasks
  learning difftop::learning
  baselines difftop::baselines
  policy difftop::policy
  rl difftop::rl
  apps difftop::apps
)
list(LENGTH DIFFTOP_TEST_LIBS n)
math(EXPR last "${n} - 1")
foreach(i RANGE 0 ${last} 2)
  math(EXPR j "${i} + 1")
  list(GET DIFFTOP_TEST_LIBS ${i} module)
  list(GET DIFFTOP_TEST_LIBS ${j} lib)
  file(GLOB all_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cc)
  file(GLOB learning_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_learning_test.cc)
  set(unit_tests ${all_tests})
  if(learning_tests)
    list(REMOVE_ITEM unit_tests ${learning_tests})
  endif()
  file(GLOB helpers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_testing.cc)
  # The learned policies' test helpers (toy demonstration files, loading through the project's policy
  # registry) serve the policy framework, the policies and the apps.
  if(module STREQUAL "learning" OR module STREQUAL "policy" OR module STREQUAL "apps")
    file(GLOB policy_helpers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/baselines/*_testing.cc)
    list(APPEND helpers ${policy_helpers})
  endif()
  if(unit_tests)
    add_executable(difftop_${module}_tests ${unit_tests} ${helpers})
    target_link_libraries(difftop_${module}_tests PRIVATE ${lib} GTest::gmock GTest::gtest_main)
    # Policy tests load and train through the registry of every policy (apps/policies.h).
    if(module STREQUAL "learning" OR module STREQUAL "baselines" OR module STREQUAL "policy")
      target_link_libraries(difftop_${module}_tests PRIVATE difftop::apps)
    endif()
    gtest_discover_tests(difftop_${module}_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
  endif()
  if(learning_tests)
    add_executable(difftop_${module}_learning_tests ${learning_tests} ${helpers})
    target_link_libraries(difftop_${module}_learning_tests PRIVATE ${lib} difftop::apps GTest::gmock GTest::gtest_main)
    gtest_discover_tests(difftop_${module}_learning_tests PROPERTIES LABELS learning DISCOVERY_TIMEOUT 60)
  endif()
endforeach()

# The HDF5 tests write files as other tools write them (h5py's variable-length strings) with HDF5's own API.
if(TARGET difftop_core_tests)
  target_link_libraries(difftop_core_tests PRIVATE HDF5::HDF5)
endif()

# The benchmark runner's tests (tests/apps/runner_test.cc) run suites end to end, which starts
# `difftop bench-cell` worker processes: they need the difftop executable and its path.
if(TARGET difftop_apps_tests)
  add_dependencies(difftop_apps_tests difftop)
  target_compile_definitions(difftop_apps_tests PRIVATE DIFFTOP_EXECUTABLE="$<TARGET_FILE:difftop>")
endif()
