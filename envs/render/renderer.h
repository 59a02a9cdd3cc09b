#pragma once
/// Offscreen OpenGL renderer: RGB, metric depth and segmentation of a scene of triangle meshes, headless
/// through EGL (no window system). On a machine without a GPU it runs on Mesa's llvmpipe (CPU) through
/// EGL_MESA_platform_surfaceless; with a GPU it uses the vendor's EGL device (EGL_EXT_platform_device,
/// e.g. NVIDIA). It knows nothing of Bullet: envs/ gives it meshes (envs/render/mesh.h) and poses.
///
/// Example:
///   std::unique_ptr<Renderer> renderer = Renderer::Create();    // throws std::runtime_error if no EGL
///   const int box = renderer->AddMesh(MakeBox({0.05, 0.05, 0.05}));
///   const int red = renderer->AddInstance(box, Material{{1, 0, 0, 1}}, /*segmentation_id=*/7);
///   renderer->SetPose(red, Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0.05)));
///   const Intrinsics K = Intrinsics::FromFov(84, 84, 60.0);
///   const Eigen::Isometry3d X_WC = LookAt({0.4, 0, 0.4}, {0, 0, 0.05});  // OpenCV camera axes
///   CameraImage image;
///   renderer->Render(K, X_WC, RenderSettings{}, &image);        // image.rgb, .depth_m, .segmentation
///   renderer->ClearScene();                                     // at the next episode reset
///
/// Images (core/observation.h): row-major, row 0 at the top; pixel (u, v) shows what the ray from the
/// camera centre through the continuous image point (u + 0.5, v + 0.5) hits first, i.e. the ray along
/// ((u + 0.5 - cx) / fx, (v + 0.5 - cy) / fy, 1) in the camera frame C. There is no anti-aliasing, so
/// every pixel shows exactly one surface (or the background).
///  - rgb: height * width * 3 bytes, R G B. Colour = material rgba.rgb (times the texture's rgb if it has
///    one) * (ambient + diffuse * max(0, n . l)), clamped to [0, 1] and rounded to 8 bits; n is the
///    interpolated normal turned towards the camera (surfaces are lit on both sides), l the direction
///    towards the light. No gamma curve, no shadows. Alpha is ignored (everything is opaque).
///  - depth_m: z along the optical axis in metres (not the distance along the ray), +inf where the ray
///    hits nothing between near_m and far_m (geometry outside [near_m, far_m] is clipped away).
///    Error bound: the rendered depth is the z of the mesh's triangle at the pixel centre to within
///    1e-5 * z (float32 arithmetic: eye-space z is interpolated and written to an R32F attachment; no
///    depth-buffer inversion; measured <= 4e-7 * z in tests/envs/render_test.cc). Against the true shape
///    add the mesh's tessellation error (mesh.h). The occlusion test uses a 24-bit depth buffer:
///    surfaces closer than about 6e-8 * z^2 / near_m (6 um at z = 1 m with near_m = 0.01) may occlude
///    each other either way.
///  - segmentation: the segmentation_id of the instance the pixel shows, -1 for the background.
///
/// Cost (Mesa 22.3 llvmpipe on the project's 2-core machine, bench/render_bench.cc): an 84x84 frame of a
/// table, 8 boxes and the T block with RGB, depth and segmentation read back takes ~0.2-0.35 ms of one
/// core (LP_NUM_THREADS=0), 128x128 ~0.4-0.5 ms; depth only ~0.2 ms. By default llvmpipe spreads each
/// frame over one worker thread per core; set LP_NUM_THREADS=0 in the environment (before the first
/// Renderer is created) to render in the calling thread, e.g. when every core runs its own worker.
/// Create() takes 0.1-0.3 s for the first Renderer of a process and ~10 ms for more. Rendering the same image
/// size again does not allocate: the output vectors are resized (a no-op) and read into directly.
/// Determinism: the same scene, camera and settings give byte-identical images on the same machine and
/// driver, run after run (not across drivers: llvmpipe and a GPU may round colours differently).
///
/// Thread-safety: a Renderer owns an OpenGL context, which is current on one thread at a time. Create and
/// use each Renderer on one thread (one Renderer per worker thread). Several Renderers may live on the
/// same thread: each call makes its own context current first.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <string>

#include "core/observation.h"
#include "envs/render/mesh.h"

namespace difftop {

/// How to reach OpenGL through EGL.
struct RendererOptions {
  /// "auto": the first hardware EGL device (a GPU) if the EGL device platform lists one, else Mesa's
  ///         surfaceless platform (llvmpipe on the CPU), else any EGL device (e.g. Mesa's software device).
  /// "surfaceless": only EGL_MESA_platform_surfaceless.
  /// "device": only EGL_EXT_platform_device (eglQueryDevicesEXT), device `device_index`.
  /// The environment variable DIFFTOP_EGL_PLATFORM, when set and not empty, overrides this field.
  std::string egl_platform = "auto";
  /// With "device": the index into eglQueryDevicesEXT's list; -1 tries each device in turn, hardware
  /// devices first. Ignored by the other platforms.
  int device_index = -1;

  /// True if the fields are valid; else false with the reason in *error.
  bool IsValid(std::string* error) const;
};

/// The look of one instance.
struct Material {
  Eigen::Vector4f rgba = Eigen::Vector4f(0.8f, 0.8f, 0.8f, 1.0f);  // linear colour in [0, 1]; alpha ignored
  int texture = -1;  // AddTexture id, or -1: untextured. Needs a mesh with uvs.
};

/// Per-Render settings.
struct RenderSettings {
  double near_m = 0.01;  // clip planes, along the optical axis; 0 < near_m < far_m
  double far_m = 10.0;
  bool rgb = true;  // which images to produce; the others are left empty
  bool depth = true;
  bool segmentation = true;
  /// Direction in which the directional light travels, in the world frame (need not be unit length).
  Eigen::Vector3d light_direction_W = Eigen::Vector3d(0.3, 0.2, -1.0);
  double ambient = 0.35;                                     // colour scale of the ambient term
  double diffuse = 0.65;                                     // colour scale of the Lambert term
  Eigen::Vector3d background_rgb = Eigen::Vector3d::Zero();  // in [0, 1]
};

/// The renderer. Scene objects are referred to by the small integer ids that Add*() return (0, 1, 2, ...
/// in order); ClearScene() invalidates all of them. Invalid ids and sizes throw std::invalid_argument.
class Renderer {
 public:
  /// Creates the EGL display and an OpenGL 3.3 core context, current on the calling thread. Throws
  /// std::runtime_error saying what was tried and how to fix it when no platform works.
  static std::unique_ptr<Renderer> Create(const RendererOptions& options = {});

  virtual ~Renderer() = default;
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Platform, GL_RENDERER and GL_VERSION, e.g. "EGL surfaceless: llvmpipe (LLVM 15.0.6, 256 bits), 4.5
  /// (Core Profile) Mesa 22.3.6".
  virtual const std::string& description() const = 0;

  /// Uploads the mesh (mesh.IsValid() must hold) to GPU buffers once; returns its id.
  virtual int AddMesh(const TriangleMesh& mesh) = 0;
  /// Loads a PNG (8- or 16-bit, grey, RGB or RGBA; alpha ignored) into a mipmapped, repeating texture;
  /// returns its id. `path` is used as is. Throws DataError "<path>: ..." if the file is missing or
  /// not a readable PNG.
  virtual int AddTexture(const std::string& path) = 0;
  /// Adds a visible instance of a mesh at the identity pose; returns its id. segmentation_id is what its
  /// pixels hold in CameraImage::segmentation (any value; -1 is also the background's).
  virtual int AddInstance(int mesh, const Material& material, int segmentation_id) = 0;
  /// Sets the pose of the instance's object frame O in the world W.
  virtual void SetPose(int instance, const Eigen::Isometry3d& X_WO) = 0;
  virtual void SetVisible(int instance, bool visible) = 0;
  /// Removes all instances, meshes and textures and frees their GPU memory (the framebuffer and the
  /// shader stay). Call it at every episode reset; ids start again at 0.
  virtual void ClearScene() = 0;

  /// Renders the scene seen by a pinhole camera with intrinsics K at pose X_WC (OpenCV axes) and fills
  /// out->intrinsics, out->X_WC and the images requested by `settings` (the others are cleared; out->name
  /// is left alone). Throws std::invalid_argument if K has a non-positive size or focal length, if
  /// settings.near_m / far_m are not 0 < near_m < far_m, or if K is larger than the GL limits.
  virtual void Render(const Intrinsics& K, const Eigen::Isometry3d& X_WC, const RenderSettings& settings,
                      CameraImage* out) = 0;

 protected:
  Renderer() = default;
};

}  // namespace difftop
