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

# `difftop bench --launcher slurm` on a real single-node Slurm (scripts/slurm_test.sh: starts munged,
# slurmctld and slurmd under a temporary directory and stops them on exit; under 2 minutes). Label
# `slurm`; skipped (exit 77) where Slurm is missing and cannot be installed.
if(TARGET difftop)
  add_test(NAME slurm_launcher COMMAND ${PROJECT_SOURCE_DIR}/scripts/slurm_test.sh $<TARGET_FILE:difftop>)
  set_tests_properties(slurm_launcher PROPERTIES LABELS slurm SKIP_RETURN_CODE 77 TIMEOUT 900)
endif()

# The Python module's tests (tests/python/, pytest; label "python"): one ctest test per file, run by the
# interpreter the module was built for, with the module and the difftop executable of this build.
if(DIFFTOP_PYTHON)
  file(GLOB python_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  foreach(test_file ${python_tests})
    get_filename_component(name ${test_file} NAME_WE)
    add_test(NAME python.${name}
             COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test_file}
             WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/python)
    set_tests_properties(python.${name} PROPERTIES LABELS python
                         ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${CMAKE_BINARY_DIR}/python;DIFFTOP_EXECUTABLE=$<TARGET_FILE:difftop>")
  endforeach()
endif()
