cmake_minimum_required(VERSION 3.25)
project(difftop VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(DIFFTOP_NATIVE "Build for this machine's CPU (-march=native); turn off for portable binaries" ON)
option(DIFFTOP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(DIFFTOP_BUILD_BENCH "Build difftop_bench (Google Benchmark)" ON)
option(DIFFTOP_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer (scripts/sanitize.sh)" OFF)
option(DIFFTOP_PYTHON "Build the Python module difftop (pybind11) into build/python/ (docs/python.md); needs \
pybind11-dev, python3-dev and python3-numpy; turn off where they are missing" ON)
option(DIFFTOP_FUZZ "DIFFTOP_SANITIZE, coverage instrumentation and the libFuzzer harnesses of fuzz/ (clang only; \
scripts/fuzz.sh)" OFF)

# Release flags: -O3 (toolchain.md: -O2 loses 3.4x on Eigen GEMM) and, by default, the host's ISA.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
if(DIFFTOP_NATIVE)
  add_compile_options(-march=native)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)
# GCC < 13 warns about its own AVX-512 intrinsics headers (_mm512_undefined_* self-initialization, GCC
# PR 105593) wherever Eigen's vectorized kernels are inlined: a known false positive, not ours.
if(DIFFTOP_NATIVE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-maybe-uninitialized)
endif()
add_link_options(-fuse-ld=lld)
# Sanitized builds: every object checked by ASan and UBSan (aborting on the first report). The fuzzers
# (fuzz/README.md) also need every object instrumented for coverage (-fsanitize=fuzzer-no-link); their
# harnesses link libFuzzer's main. The tests and the CLI of a fuzzing build are sanitized builds as well.
if(DIFFTOP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "DIFFTOP_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++-14 "
                        "-DCMAKE_C_COMPILER=clang-14, or use scripts/fuzz.sh")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
elseif(DIFFTOP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# The repository root (DIFFTOP_SOURCE_DIR, defined for core/paths.cc only, so that other objects do not
# depend on where the checkout lives) lets the program find tasks/configs and assets/ without
# installation; DIFFTOP_ROOT in the environment overrides it at run time.

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(Threads REQUIRED)
find_package(PCL 1.13 REQUIRED COMPONENTS common io filters search kdtree)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(Bullet REQUIRED)  # MODULE mode: absolute include dirs (toolchain.md)
# Physics runs in double precision: Debian ships Bullet's float64 build beside the float one.
set(DIFFTOP_BULLET_LIBRARIES)
foreach(lib BulletDynamics BulletCollision LinearMath)
  find_library(DIFFTOP_${lib}_F64 NAMES ${lib}-float64 REQUIRED)
  list(APPEND DIFFTOP_BULLET_LIBRARIES ${DIFFTOP_${lib}_F64})
endforeach()
find_package(Ceres 2.1 REQUIRED)
find_package(assimp REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(Boost REQUIRED)

# The Python module (python/) is a shared object linking the static libraries: not in sanitized builds (an
# ASan runtime cannot be loaded into a Python interpreter that was not started with it).
if(DIFFTOP_PYTHON AND (DIFFTOP_SANITIZE OR DIFFTOP_FUZZ))
  message(STATUS "difftop: the Python module is not built in sanitized builds (DIFFTOP_PYTHON ignored)")
  set(DIFFTOP_PYTHON OFF)
endif()
if(DIFFTOP_PYTHON)
  # Debian's interpreter (with python3-numpy, python3-torch, python3-h5py), not the first python3 on PATH
  # (e.g. a pyenv build): -DPython3_EXECUTABLE=<path> chooses another one, with numpy and pytest installed.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Interpreter of the Python module and its tests")
  endif()
  find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 2.10 CONFIG)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "DIFFTOP_PYTHON needs pybind11: apt-get install pybind11-dev (scripts/setup.sh installs it), "
                        "or configure with -DDIFFTOP_PYTHON=OFF to build without the Python module")
  endif()
endif()

# Includes are rooted at the repository: #include "policy/trajectory_optimizer.h".
include_directories(${CMAKE_SOURCE_DIR})

add_subdirectory(core)
add_subdirectory(perception)
add_subdirectory(envs)
add_subdirectory(tasks)
add_subdirectory(learning)
add_subdirectory(baselines)
add_subdirectory(policy)
add_subdirectory(rl)
add_subdirectory(apps)
if(DIFFTOP_PYTHON)
  add_subdirectory(python)
endif()
if(DIFFTOP_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(DIFFTOP_FUZZ)
  add_subdirectory(fuzz)
endif()
if(DIFFTOP_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()

# With the Python module, every library of the build (whichever module defines it) goes into the module's
# shared object, so their objects are position-independent; -fno-semantic-interposition lets GCC inline
# and call their functions directly as in the PIE executables, which run the same code either way (the
# executables' own objects are unchanged).
function(difftop_position_independent_libraries dir)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(target ${targets})
    get_target_property(type ${target} TYPE)
    if(type STREQUAL "STATIC_LIBRARY" OR type STREQUAL "OBJECT_LIBRARY")
      set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
      if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
        target_compile_options(${target} PRIVATE -fno-semantic-interposition)
      endif()
    endif()
  endforeach()
  get_property(subdirectories DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(subdirectory ${subdirectories})
    difftop_position_independent_libraries(${subdirectory})
  endforeach()
endfunction()
if(DIFFTOP_PYTHON)
  difftop_position_independent_libraries(${CMAKE_SOURCE_DIR})
endif()
