#pragma once
/// The C++ side of the Python module `difftop` (python/difftop/__init__.py is its public face): the
/// module `difftop._core`, built by python/CMakeLists.txt into build/python/difftop/.
///
///   Env, VecEnv, task_info, tasks            python/src/env_bindings.cc
///   Policy, load_policy, evaluate, train,    python/src/run_bindings.cc
///   record_demos, bench, report, add_to_results, policies
///
/// Errors: ConfigError and DataError (core/errors.h) become difftop.ConfigError and difftop.DataError
/// (both subclasses of difftop.InputError, a ValueError) with the C++ message (located: "<file>:<line>:
/// ..."); other C++ exceptions become RuntimeError with their what(). Every long call (reset, step,
/// evaluate, train, bench) releases the GIL.

#include <pybind11/pybind11.h>

namespace difftop::python {

namespace py = pybind11;

void BindEnvs(py::module_& m);
void BindRuns(py::module_& m);

}  // namespace difftop::python
