#pragma once
/// Conversions between the C++ types and Python: observations as dicts of numpy arrays (the keys of the
/// demonstration files, core/demo_file.h), actions from array-likes, JSON values as Python objects.
///
/// Observation -> dict (ObservationToDict) moves the C++ buffers into the arrays: no pixel or point is
/// copied. Keys, for the requested modes: "agent_pos" (P,) float32 proprioception, always; "object" (S,)
/// float32 privileged state in mode state; "rgb_<camera>" (H, W, 3) uint8 per camera in mode rgb
/// ("depth_<camera>" (H, W) float32 metres with keep_depth); "points" (N, 3 or 6) float32 in mode
/// pointcloud (x, y, z [, r, g, b]): exactly what the demonstration files store at each step.
/// dict -> Observation (DictToObservation) copies (a policy keeps its history).
///
/// All functions need the GIL.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "core/observation.h"

namespace difftop::python {

namespace py = pybind11;

py::dict ObservationToDict(Observation&& obs, const std::vector<std::string>& modes);
/// The (H, W, 3) uint8 array of image.rgb (moved, not copied).
py::array RgbToArray(CameraImage&& image);
/// Reads the keys above (whichever are present); ValueError naming the key for a wrong dtype or shape.
Observation DictToObservation(const py::dict& obs);
/// An array-like of `dim` numbers (any float dtype; converted to float32); ValueError naming `what` and
/// the expected shape otherwise.
Eigen::VectorXf ToAction(const py::handle& action, int dim, const std::string& what);
/// Through json.loads: numbers, strings, null (None), lists and dicts.
py::object JsonToPython(const Json& json);

}  // namespace difftop::python
