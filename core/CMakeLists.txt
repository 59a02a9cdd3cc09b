add_library(difftop_core
  errors.cc
  h5.cc
  observation.cc
  paths.cc
  rng.cc
  yaml_io.cc
)
add_library(difftop::core ALIAS difftop_core)
target_link_libraries(difftop_core PUBLIC Eigen3::Eigen yaml-cpp Threads::Threads)
# HDF5 stays out of the public headers (core/h5.h is a pimpl), so it links privately.
target_link_libraries(difftop_core PRIVATE HDF5::HDF5)
# Subfolders add their sources to difftop_core.
foreach(sub nn)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
