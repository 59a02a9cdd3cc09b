#include "python/src/convert.h"

#include <algorithm>
#include <type_traits>
#include <utility>

namespace difftop::python {
namespace {

bool Has(const std::vector<std::string>& modes, const char* mode) {
  return std::find(modes.begin(), modes.end(), mode) != modes.end();
}

// A numpy array over the buffer of `container`, which moves into a capsule the array owns: no copy.
template <class Container>
py::array Adopt(Container&& container, std::vector<py::ssize_t> shape) {
  using C = std::remove_reference_t<Container>;
  auto* owner = new C(std::move(container));
  py::capsule capsule(owner, [](void* p) { delete static_cast<C*>(p); });
  using T = std::remove_cv_t<std::remove_reference_t<decltype(*owner->data())>>;
  return py::array_t<T>(std::move(shape), owner->data(), capsule);
}

[[noreturn]] void BadKey(const std::string& key, const std::string& expected, const py::array& a) {
  std::string shape;
  for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
  throw py::value_error("observation '" + key + "': expected " + expected + ", got an array of shape (" + shape +
                        ") and dtype " + py::str(a.dtype()).cast<std::string>());
}

// obs[key] as a C-contiguous array of T (float arrays of another float type are converted).
template <class T>
py::array_t<T, py::array::c_style> Get(const py::dict& obs, const std::string& key, const std::string& expected) {
  py::array any = py::array::ensure(obs[py::str(key)]);
  if (!any) throw py::value_error("observation '" + key + "': expected " + expected + ", got a non-array");
  if constexpr (std::is_same_v<T, uint8_t>) {
    if (!py::isinstance<py::array_t<uint8_t>>(any)) BadKey(key, expected, any);
  }
  return py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(any);
}

Eigen::VectorXf Vector(const py::dict& obs, const std::string& key) {
  const auto a = Get<float>(obs, key, "a 1-d float array");
  if (a.ndim() != 1) BadKey(key, "a 1-d float array", a);
  return Eigen::Map<const Eigen::VectorXf>(a.data(), a.shape(0));
}

}  // namespace

py::dict ObservationToDict(Observation&& obs, const std::vector<std::string>& modes) {
  py::dict d;
  const py::ssize_t p = obs.proprio.size(), s = obs.state.size();
  d["agent_pos"] = Adopt(std::move(obs.proprio), {p});
  if (Has(modes, "state")) d["object"] = Adopt(std::move(obs.state), {s});
  for (CameraImage& v : obs.images) {
    const py::ssize_t h = v.intrinsics.height, w = v.intrinsics.width;
    if (!v.rgb.empty()) d[py::str("rgb_" + v.name)] = Adopt(std::move(v.rgb), {h, w, 3});
    if (!v.depth_m.empty()) d[py::str("depth_" + v.name)] = Adopt(std::move(v.depth_m), {h, w});
  }
  if (Has(modes, "pointcloud")) {
    // Eigen's column-major rows x N storage is the row-major (N, rows) array of points.
    const py::ssize_t rows = obs.points.rows(), n = obs.points.cols();
    d["points"] = Adopt(std::move(obs.points), {n, rows});
  }
  return d;
}

py::array RgbToArray(CameraImage&& image) {
  return Adopt(std::move(image.rgb), {image.intrinsics.height, image.intrinsics.width, 3});
}

Observation DictToObservation(const py::dict& obs) {
  Observation o;
  for (const auto& [key_handle, value] : obs) {
    const std::string key = py::str(key_handle);
    if (key == "agent_pos") {
      o.proprio = Vector(obs, key);
    } else if (key == "object") {
      o.state = Vector(obs, key);
    } else if (key.rfind("rgb_", 0) == 0) {
      const auto a = Get<uint8_t>(obs, key, "a uint8 array of shape (H, W, 3)");
      if (a.ndim() != 3 || a.shape(2) != 3) BadKey(key, "a uint8 array of shape (H, W, 3)", a);
      CameraImage image;
      image.name = key.substr(4);
      image.intrinsics.height = static_cast<int>(a.shape(0));
      image.intrinsics.width = static_cast<int>(a.shape(1));
      image.rgb.assign(a.data(), a.data() + a.size());
      o.images.push_back(std::move(image));
    } else if (key == "points") {
      const auto a = Get<float>(obs, key, "a float array of shape (N, 3) or (N, 6)");
      if (a.ndim() != 2 || (a.shape(1) != 3 && a.shape(1) != 6))
        BadKey(key, "a float array of shape (N, 3) or (N, 6)", a);
      o.points = Eigen::Map<const Eigen::MatrixXf>(a.data(), a.shape(1), a.shape(0));
    }
  }
  return o;
}

Eigen::VectorXf ToAction(const py::handle& action, int dim, const std::string& what) {
  const auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(action);
  if (!a || a.ndim() != 1 || a.shape(0) != dim) {
    throw py::value_error(what + ": expected " + std::to_string(dim) + " numbers in [-1, 1] (shape (" +
                          std::to_string(dim) + ",)), got " + py::repr(action).cast<std::string>());
  }
  return Eigen::Map<const Eigen::VectorXf>(a.data(), dim);
}

py::object JsonToPython(const Json& json) {
  return py::module_::import("json").attr("loads")(DumpJson(json));
}

}  // namespace difftop::python
