add_library(difftop_core
  atomic_file.cc
  checkpoint.cc
  dataset.cc
  demo_file.cc
  digest.cc
  errors.cc
  format.cc
  h5.cc
  json_io.cc
  numdiff.cc
  parallel.cc
  obs_batch.cc
  observation.cc
  paths.cc
  progress.cc
  rng.cc
  sandbox.cc
  stats.cc
  yaml_checks.cc
  yaml_io.cc
  yaml_merge.cc
)
add_library(difftop::core ALIAS difftop_core)
target_link_libraries(difftop_core PUBLIC Eigen3::Eigen yaml-cpp nlohmann_json::nlohmann_json Threads::Threads)
# nlohmann-json's exceptions name the place of a bad value ("(/train/steps) type must be number"). PUBLIC:
# the setting selects the library's ABI namespace, so every translation unit that uses it must agree.
target_compile_definitions(difftop_core PUBLIC JSON_DIAGNOSTICS=1)
set_source_files_properties(paths.cc PROPERTIES COMPILE_DEFINITIONS "DIFFTOP_SOURCE_DIR=\"${CMAKE_SOURCE_DIR}\"")
# HDF5 stays out of the public headers (core/h5.h is a pimpl), so it links privately.
target_link_libraries(difftop_core PRIVATE HDF5::HDF5)
# Eigen packs GEMM blocks on the stack up to this size (default 128 KiB), else on the heap: 1 MiB keeps
# the products of the networks' hot loops (layers up to 512 wide) allocation-free. PUBLIC so that every
# translation unit instantiates Eigen's kernels the same way.
target_compile_definitions(difftop_core PUBLIC EIGEN_STACK_ALLOCATION_LIMIT=1048576)
# Subfolders add their sources to difftop_core.
foreach(sub nn)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
