// PYBIND11_MODULE(_core): see python/src/bindings.h.
#include "core/errors.h"
#include "python/src/bindings.h"

PYBIND11_MODULE(_core, m) {
  namespace py = pybind11;
  using namespace difftop;
  m.doc() = "difftop's C++ core (use the package difftop)";
  // Translators are tried newest first: the subclasses after their base.
  static py::exception<InputError> input_error(m, "InputError", PyExc_ValueError);
  static py::exception<ConfigError> config_error(m, "ConfigError", input_error.ptr());
  static py::exception<DataError> data_error(m, "DataError", input_error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ConfigError& e) {
      config_error(e.what());
    } catch (const DataError& e) {
      data_error(e.what());
    } catch (const InputError& e) {
      input_error(e.what());
    }
  });
  python::BindEnvs(m);
  python::BindRuns(m);
}
