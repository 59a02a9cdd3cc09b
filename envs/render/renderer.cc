#include "envs/render/renderer.h"

#define GL_GLEXT_PROTOTYPES 1
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/gl.h>
#include <GL/glext.h>
#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <mutex>
#include <stdexcept>
#include <utility>
#include <vector>

#include "core/errors.h"

namespace difftop {
namespace {

const char kFixHint[] =
    "To fix: on a machine without a GPU install Mesa's EGL and software rasterizer (Debian/Ubuntu: apt-get "
    "install libegl1 libegl-mesa0 libgl1-mesa-dri); on an NVIDIA machine install the driver's EGL library "
    "(libnvidia-egl / libEGL_nvidia.so) and make /dev/nvidia* visible (containers: "
    "NVIDIA_DRIVER_CAPABILITIES=graphics). Choose a platform with DIFFTOP_EGL_PLATFORM=surfaceless or "
    "DIFFTOP_EGL_PLATFORM=device.";

std::string Hex(unsigned value) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%04x", value);
  return buf;
}

std::string EglErrorName(EGLint error) {
  static const std::pair<EGLint, const char*> kNames[] = {{EGL_NOT_INITIALIZED, "EGL_NOT_INITIALIZED"},
                                                          {EGL_BAD_ACCESS, "EGL_BAD_ACCESS"},
                                                          {EGL_BAD_ALLOC, "EGL_BAD_ALLOC"},
                                                          {EGL_BAD_ATTRIBUTE, "EGL_BAD_ATTRIBUTE"},
                                                          {EGL_BAD_CONFIG, "EGL_BAD_CONFIG"},
                                                          {EGL_BAD_CONTEXT, "EGL_BAD_CONTEXT"},
                                                          {EGL_BAD_DISPLAY, "EGL_BAD_DISPLAY"},
                                                          {EGL_BAD_MATCH, "EGL_BAD_MATCH"},
                                                          {EGL_BAD_PARAMETER, "EGL_BAD_PARAMETER"},
                                                          {EGL_BAD_SURFACE, "EGL_BAD_SURFACE"},
                                                          {EGL_SUCCESS, "no EGL error set"}};
  for (const auto& [code, name] : kNames) {
    if (code == error) return name;
  }
  return "EGL error " + Hex(static_cast<unsigned>(error));
}

[[noreturn]] void ThrowEgl(const std::string& what) {
  throw std::runtime_error(what + " failed (" + EglErrorName(eglGetError()) + ")");
}

bool HasExtension(const char* extensions, const char* name) {
  if (extensions == nullptr) return false;
  const size_t n = std::strlen(name);
  for (const char* p = std::strstr(extensions, name); p != nullptr; p = std::strstr(p + n, name)) {
    if ((p == extensions || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  }
  return false;
}

void CheckGl(const char* what) {
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) throw std::runtime_error("OpenGL error " + Hex(error) + " in " + what);
}

/// eglInitialize / eglTerminate are per display, and a platform gives every caller the same display:
/// count the renderers on each display and terminate it with the last one.
std::mutex g_display_mutex;
std::map<EGLDisplay, int> g_display_users;

void AcquireDisplay(EGLDisplay display) {
  std::lock_guard<std::mutex> lock(g_display_mutex);
  int& users = g_display_users[display];
  if (users == 0) {
    EGLint major = 0, minor = 0;
    if (!eglInitialize(display, &major, &minor)) {
      g_display_users.erase(display);
      ThrowEgl("eglInitialize");
    }
  }
  ++users;
}

void ReleaseDisplay(EGLDisplay display) {
  std::lock_guard<std::mutex> lock(g_display_mutex);
  auto it = g_display_users.find(display);
  if (it == g_display_users.end()) return;
  if (--it->second == 0) {
    eglTerminate(display);
    g_display_users.erase(it);
  }
}

/// One way to get an EGL display.
struct EglTarget {
  std::string name;  // "surfaceless" or "device <i> (<details>)"
  EGLenum platform = 0;
  void* native_display = nullptr;  // EGLDeviceEXT for the device platform
  int device_index = -1;           // index in eglQueryDevicesEXT's list, for the device platform
};

struct DeviceList {
  std::vector<EglTarget> hardware, software;
  std::string problem;  // why there are none, if so
};

DeviceList ListDevices(const char* client_extensions) {
  DeviceList list;
  if (!HasExtension(client_extensions, "EGL_EXT_platform_device") ||
      !(HasExtension(client_extensions, "EGL_EXT_device_enumeration") ||
        HasExtension(client_extensions, "EGL_EXT_device_base"))) {
    list.problem = "EGL client extensions EGL_EXT_platform_device / EGL_EXT_device_enumeration are missing";
    return list;
  }
  auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  auto query_string =
      reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(eglGetProcAddress("eglQueryDeviceStringEXT"));
  if (query_devices == nullptr || query_string == nullptr) {
    list.problem = "eglQueryDevicesEXT is not available";
    return list;
  }
  EGLint count = 0;
  if (!query_devices(0, nullptr, &count) || count <= 0) {
    list.problem = "eglQueryDevicesEXT lists no devices";
    return list;
  }
  std::vector<EGLDeviceEXT> devices(count);
  query_devices(count, devices.data(), &count);
  for (EGLint i = 0; i < count; ++i) {
    const char* extensions = query_string(devices[i], EGL_EXTENSIONS);
    const bool software = HasExtension(extensions, "EGL_MESA_device_software");
    std::string details = software ? "software" : "hardware";
    if (HasExtension(extensions, "EGL_EXT_device_drm")) {
      if (const char* file = query_string(devices[i], EGL_DRM_DEVICE_FILE_EXT))
        details += std::string(", ") + file;
    }
    EglTarget target{"device " + std::to_string(i) + " (" + details + ")", EGL_PLATFORM_DEVICE_EXT,
                     devices[i], i};
    (software ? list.software : list.hardware).push_back(target);
  }
  return list;
}

// The one shader program. Vertex positions go from the object frame O to the camera frame C (OpenCV
// axes) with u_X_CO, then to clip space with u_P, which maps the continuous image point (u, v) to window
// coordinates (u, v): the image is drawn with GL's window y = image v, so framebuffer row 0 (GL's first
// row) is image row 0 (the top) and glReadPixels needs no flip.
const char kVertexShader[] = R"(#version 330 core
layout(location = 0) in vec3 a_p_O;
layout(location = 1) in vec3 a_n_O;
layout(location = 2) in vec2 a_uv;
uniform mat4 u_X_CO;
uniform mat4 u_P;
out vec3 v_p_C;
out vec3 v_n_C;
out vec2 v_uv;
void main() {
  vec4 p_C = u_X_CO * vec4(a_p_O, 1.0);
  v_p_C = p_C.xyz;
  v_n_C = mat3(u_X_CO) * a_n_O;
  v_uv = a_uv;
  gl_Position = u_P * p_C;
}
)";

const char kFragmentShader[] = R"(#version 330 core
in vec3 v_p_C;
in vec3 v_n_C;
in vec2 v_uv;
uniform vec4 u_rgba;
uniform int u_segmentation_id;
uniform bool u_textured;
uniform sampler2D u_texture;
uniform vec3 u_to_light_C;
uniform float u_ambient;
uniform float u_diffuse;
layout(location = 0) out vec4 o_rgba;
layout(location = 1) out float o_depth_m;
layout(location = 2) out int o_segmentation;
void main() {
  vec3 n = normalize(v_n_C);
  if (dot(n, v_p_C) > 0.0) n = -n;  // lit on both sides: turn the normal towards the camera
  vec3 base = u_rgba.rgb;
  if (u_textured) base *= texture(u_texture, vec2(v_uv.x, 1.0 - v_uv.y)).rgb;  // OBJ v points up
  float light = u_ambient + u_diffuse * max(dot(n, u_to_light_C), 0.0);
  o_rgba = vec4(clamp(base * light, 0.0, 1.0), 1.0);
  o_depth_m = v_p_C.z;
  o_segmentation = u_segmentation_id;
}
)";

// toolchain.md reports that on llvmpipe a program linked before the context's first draw call stays ~7x
// slower, so the constructor draws once with this throwaway program before linking the real one. (With
// Mesa 22.3.6 on this project's machine, bench/render_bench.cc shows no difference either way; the draw
// costs well under a millisecond once per Renderer.)
const char kWarmUpVertexShader[] = R"(#version 330 core
void main() { gl_Position = vec4(float(gl_VertexID % 2), float(gl_VertexID / 2), 0.0, 1.0); }
)";
const char kWarmUpFragmentShader[] = R"(#version 330 core
layout(location = 0) out vec4 o_rgba;
void main() { o_rgba = vec4(1.0); }
)";

GLuint CompileShader(GLenum kind, const char* source) {
  const GLuint shader = glCreateShader(kind);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    char log[2048] = {0};
    glGetShaderInfoLog(shader, sizeof(log), nullptr, log);
    glDeleteShader(shader);
    throw std::runtime_error(std::string("shader compilation failed: ") + log);
  }
  return shader;
}

GLuint LinkProgram(const char* vertex_source, const char* fragment_source) {
  const GLuint vs = CompileShader(GL_VERTEX_SHADER, vertex_source);
  const GLuint fs = CompileShader(GL_FRAGMENT_SHADER, fragment_source);
  const GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = GL_FALSE;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (ok != GL_TRUE) {
    char log[2048] = {0};
    glGetProgramInfoLog(program, sizeof(log), nullptr, log);
    glDeleteProgram(program);
    throw std::runtime_error(std::string("shader link failed: ") + log);
  }
  return program;
}

/// Camera frame (OpenCV axes) -> clip space such that window x = fx x / z + cx, window y = fy y / z + cy
/// (continuous pixel coordinates), and window depth 0 at z = near, 1 at z = far.
Eigen::Matrix4f ProjectionMatrix(const Intrinsics& K, double near_m, double far_m) {
  Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
  P(0, 0) = 2.0 * K.fx / K.width;
  P(0, 2) = 2.0 * K.cx / K.width - 1.0;
  P(1, 1) = 2.0 * K.fy / K.height;
  P(1, 2) = 2.0 * K.cy / K.height - 1.0;
  P(2, 2) = (far_m + near_m) / (far_m - near_m);
  P(2, 3) = -2.0 * far_m * near_m / (far_m - near_m);
  P(3, 2) = 1.0;
  return P.cast<float>();
}

class GlRenderer final : public Renderer {
 public:
  /// Opens `target`; throws std::runtime_error with the failing step.
  explicit GlRenderer(const EglTarget& target);
  ~GlRenderer() override;

  const std::string& description() const override { return description_; }
  int AddMesh(const TriangleMesh& mesh) override;
  int AddTexture(const std::string& path) override;
  int AddInstance(int mesh, const Material& material, int segmentation_id) override;
  void SetPose(int instance, const Eigen::Isometry3d& X_WO) override;
  void SetVisible(int instance, bool visible) override;
  void ClearScene() override;
  void Render(const Intrinsics& K, const Eigen::Isometry3d& X_WC, const RenderSettings& settings,
              CameraImage* out) override;

 private:
  struct GpuMesh {
    GLuint vertex_array = 0, vertex_buffer = 0, index_buffer = 0;
    GLsizei index_count = 0;
    bool has_uvs = false;
  };
  struct Instance {
    int mesh = -1;
    Material material;
    int segmentation_id = -1;
    Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
    bool visible = true;
  };

  void MakeCurrent();
  /// Destroys the context (and with it every GL object) and releases the display.
  void DestroyContext();
  void DestroyScene();
  /// (Re)allocates the attachments if the size changed.
  void ResizeFramebuffer(int width, int height);
  void CheckInstance(int instance, const char* function) const;

  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  EGLSurface surface_ = EGL_NO_SURFACE;  // a 1x1 pbuffer only where EGL_KHR_surfaceless_context is missing
  std::string description_;

  GLuint program_ = 0;
  GLint u_X_CO_ = -1, u_P_ = -1, u_rgba_ = -1, u_segmentation_id_ = -1, u_textured_ = -1, u_texture_ = -1,
        u_to_light_C_ = -1, u_ambient_ = -1, u_diffuse_ = -1;
  GLuint framebuffer_ = 0;
  GLuint colour_buffer_ = 0, depth_m_buffer_ = 0, segmentation_buffer_ = 0, depth_test_buffer_ = 0;
  int framebuffer_width_ = 0, framebuffer_height_ = 0;
  GLint max_size_ = 0;

  std::vector<GpuMesh> meshes_;
  std::vector<GLuint> textures_;
  std::vector<Instance> instances_;
  std::vector<uint8_t> rgba_;  // read-back scratch, width * height * 4
};

GlRenderer::GlRenderer(const EglTarget& target) {
  auto get_platform_display =
      reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (get_platform_display == nullptr) throw std::runtime_error("eglGetPlatformDisplayEXT is not available");
  display_ = get_platform_display(target.platform, target.native_display, nullptr);
  if (display_ == EGL_NO_DISPLAY) ThrowEgl("eglGetPlatformDisplayEXT");
  AcquireDisplay(display_);
  try {
    if (!eglBindAPI(EGL_OPENGL_API)) ThrowEgl("eglBindAPI(EGL_OPENGL_API)");
    const char* extensions = eglQueryString(display_, EGL_EXTENSIONS);
    const bool surfaceless = HasExtension(extensions, "EGL_KHR_surfaceless_context");
    const EGLint config_attributes[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE,
                                        EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig config = EGL_NO_CONFIG_KHR;
    EGLint num_configs = 0;
    if (!eglChooseConfig(display_, config_attributes, &config, 1, &num_configs) || num_configs < 1) {
      if (!surfaceless || !HasExtension(extensions, "EGL_KHR_no_config_context")) {
        throw std::runtime_error("eglChooseConfig found no OpenGL pbuffer config");
      }
      config = EGL_NO_CONFIG_KHR;
    }
    const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION,
                                         3,
                                         EGL_CONTEXT_MINOR_VERSION,
                                         3,
                                         EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                         EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                         EGL_NONE};
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, context_attributes);
    if (context_ == EGL_NO_CONTEXT) ThrowEgl("eglCreateContext(OpenGL 3.3 core)");
    if (!surfaceless) {
      const EGLint pbuffer_attributes[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
      surface_ = eglCreatePbufferSurface(display_, config, pbuffer_attributes);
      if (surface_ == EGL_NO_SURFACE) ThrowEgl("eglCreatePbufferSurface");
    }
    if (!eglMakeCurrent(display_, surface_, surface_, context_)) ThrowEgl("eglMakeCurrent");

    const char* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    const char* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    if (renderer == nullptr || version == nullptr) throw std::runtime_error("glGetString returned null");
    description_ = "EGL " + target.name + ": " + renderer + ", " + version;
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size_);

    glGenFramebuffers(1, &framebuffer_);
    glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
    GLuint buffers[4];
    glGenRenderbuffers(4, buffers);
    colour_buffer_ = buffers[0];
    depth_m_buffer_ = buffers[1];
    segmentation_buffer_ = buffers[2];
    depth_test_buffer_ = buffers[3];
    ResizeFramebuffer(16, 16);

    // The llvmpipe warm-up draw (see kWarmUpVertexShader), then the real program.
    GLuint warm_up_vertex_array = 0;
    glGenVertexArrays(1, &warm_up_vertex_array);
    glBindVertexArray(warm_up_vertex_array);
    const GLuint warm_up = LinkProgram(kWarmUpVertexShader, kWarmUpFragmentShader);
    glUseProgram(warm_up);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glFinish();
    glUseProgram(0);
    glDeleteProgram(warm_up);
    glBindVertexArray(0);
    glDeleteVertexArrays(1, &warm_up_vertex_array);

    program_ = LinkProgram(kVertexShader, kFragmentShader);
    u_X_CO_ = glGetUniformLocation(program_, "u_X_CO");
    u_P_ = glGetUniformLocation(program_, "u_P");
    u_rgba_ = glGetUniformLocation(program_, "u_rgba");
    u_segmentation_id_ = glGetUniformLocation(program_, "u_segmentation_id");
    u_textured_ = glGetUniformLocation(program_, "u_textured");
    u_texture_ = glGetUniformLocation(program_, "u_texture");
    u_to_light_C_ = glGetUniformLocation(program_, "u_to_light_C");
    u_ambient_ = glGetUniformLocation(program_, "u_ambient");
    u_diffuse_ = glGetUniformLocation(program_, "u_diffuse");
    glUseProgram(program_);
    glUniform1i(u_texture_, 0);
    glActiveTexture(GL_TEXTURE0);

    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    glDisable(GL_CULL_FACE);
    glDisable(GL_BLEND);
    glDisable(GL_DITHER);
    glDisable(GL_MULTISAMPLE);
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    CheckGl("renderer set-up");
  } catch (...) {
    DestroyContext();
    throw;
  }
}

GlRenderer::~GlRenderer() { DestroyContext(); }

void GlRenderer::DestroyContext() {
  // Destroying the context frees its buffers, textures, framebuffer and program (nothing is shared). Only
  // this context is released from the thread; another Renderer's stays current.
  if (eglGetCurrentContext() == context_)
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
  if (surface_ != EGL_NO_SURFACE) eglDestroySurface(display_, surface_);
  ReleaseDisplay(display_);
}

void GlRenderer::MakeCurrent() {
  if (eglGetCurrentContext() != context_ && !eglMakeCurrent(display_, surface_, surface_, context_)) {
    ThrowEgl("eglMakeCurrent (is this Renderer current on another thread?)");
  }
}

void GlRenderer::ResizeFramebuffer(int width, int height) {
  if (width == framebuffer_width_ && height == framebuffer_height_) return;
  const struct {
    GLuint buffer;
    GLenum format, attachment;
  } attachments[] = {{colour_buffer_, GL_RGBA8, GL_COLOR_ATTACHMENT0},
                     {depth_m_buffer_, GL_R32F, GL_COLOR_ATTACHMENT1},
                     {segmentation_buffer_, GL_R32I, GL_COLOR_ATTACHMENT2},
                     {depth_test_buffer_, GL_DEPTH_COMPONENT24, GL_DEPTH_ATTACHMENT}};
  for (const auto& a : attachments) {
    glBindRenderbuffer(GL_RENDERBUFFER, a.buffer);
    glRenderbufferStorage(GL_RENDERBUFFER, a.format, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, a.attachment, GL_RENDERBUFFER, a.buffer);
  }
  const GLenum draw_buffers[3] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
  glDrawBuffers(3, draw_buffers);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("framebuffer incomplete (status " + Hex(status) + ")");
  CheckGl("framebuffer allocation");
  framebuffer_width_ = width;
  framebuffer_height_ = height;
  rgba_.resize(static_cast<size_t>(width) * height * 4);
}

int GlRenderer::AddMesh(const TriangleMesh& mesh) {
  if (std::string problem; !mesh.IsValid(&problem)) {
    throw std::invalid_argument("Renderer::AddMesh: invalid mesh: " + problem);
  }
  MakeCurrent();
  // Interleaved vertices: position (3), normal (3), uv (2) floats.
  constexpr int kFloats = 8;
  std::vector<float> vertices(mesh.positions.size() * kFloats, 0.0f);
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    float* v = &vertices[i * kFloats];
    std::copy_n(mesh.positions[i].data(), 3, v);
    std::copy_n(mesh.normals[i].data(), 3, v + 3);
    if (!mesh.uvs.empty()) std::copy_n(mesh.uvs[i].data(), 2, v + 6);
  }
  GpuMesh gpu;
  gpu.index_count = static_cast<GLsizei>(mesh.indices.size());
  gpu.has_uvs = !mesh.uvs.empty();
  glGenVertexArrays(1, &gpu.vertex_array);
  glBindVertexArray(gpu.vertex_array);
  glGenBuffers(1, &gpu.vertex_buffer);
  glBindBuffer(GL_ARRAY_BUFFER, gpu.vertex_buffer);
  glBufferData(GL_ARRAY_BUFFER, vertices.size() * sizeof(float), vertices.data(), GL_STATIC_DRAW);
  glGenBuffers(1, &gpu.index_buffer);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, gpu.index_buffer);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, mesh.indices.size() * sizeof(uint32_t), mesh.indices.data(),
               GL_STATIC_DRAW);
  const GLsizei stride = kFloats * sizeof(float);
  for (GLuint attribute = 0; attribute < 3; ++attribute) {
    static constexpr int kOffsets[3] = {0, 3, 6}, kSizes[3] = {3, 3, 2};
    glEnableVertexAttribArray(attribute);
    glVertexAttribPointer(attribute, kSizes[attribute], GL_FLOAT, GL_FALSE, stride,
                          reinterpret_cast<const void*>(kOffsets[attribute] * sizeof(float)));
  }
  glBindVertexArray(0);
  meshes_.push_back(gpu);
  CheckGl("Renderer::AddMesh");
  return static_cast<int>(meshes_.size()) - 1;
}

int GlRenderer::AddTexture(const std::string& path) {
  png_image image;
  std::memset(&image, 0, sizeof(image));
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, path.c_str())) {
    throw DataError({path, 0, 0}, std::string("cannot read PNG texture (libpng: ") + image.message + ")");
  }
  image.format = PNG_FORMAT_RGBA;
  std::vector<uint8_t> pixels(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, pixels.data(), 0, nullptr)) {
    const std::string message = image.message;
    png_image_free(&image);
    throw DataError({path, 0, 0}, "cannot decode PNG texture (libpng: " + message + ")");
  }
  MakeCurrent();
  GLuint texture = 0;
  glGenTextures(1, &texture);
  glBindTexture(GL_TEXTURE_2D, texture);
  // Rows go up top row first, so texture t = 0 is the image's top row (the shader flips OBJ's v).
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, image.width, image.height, 0, GL_RGBA, GL_UNSIGNED_BYTE,
               pixels.data());
  glGenerateMipmap(GL_TEXTURE_2D);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
  textures_.push_back(texture);
  CheckGl("Renderer::AddTexture");
  return static_cast<int>(textures_.size()) - 1;
}

int GlRenderer::AddInstance(int mesh, const Material& material, int segmentation_id) {
  if (mesh < 0 || mesh >= static_cast<int>(meshes_.size())) {
    throw std::invalid_argument("Renderer::AddInstance: mesh id " + std::to_string(mesh) +
                                " out of range [0, " + std::to_string(meshes_.size()) + ")");
  }
  if (material.texture < -1 || material.texture >= static_cast<int>(textures_.size())) {
    throw std::invalid_argument("Renderer::AddInstance: texture id " + std::to_string(material.texture) +
                                " is neither -1 nor in [0, " + std::to_string(textures_.size()) + ")");
  }
  if (material.texture >= 0 && !meshes_[mesh].has_uvs) {
    throw std::invalid_argument("Renderer::AddInstance: mesh " + std::to_string(mesh) +
                                " has no uvs, so it cannot carry texture " +
                                std::to_string(material.texture));
  }
  Instance instance;
  instance.mesh = mesh;
  instance.material = material;
  instance.segmentation_id = segmentation_id;
  instances_.push_back(instance);
  return static_cast<int>(instances_.size()) - 1;
}

void GlRenderer::CheckInstance(int instance, const char* function) const {
  if (instance < 0 || instance >= static_cast<int>(instances_.size())) {
    throw std::invalid_argument(std::string(function) + ": instance id " + std::to_string(instance) +
                                " out of range [0, " + std::to_string(instances_.size()) + ")");
  }
}

void GlRenderer::SetPose(int instance, const Eigen::Isometry3d& X_WO) {
  CheckInstance(instance, "Renderer::SetPose");
  instances_[instance].X_WO = X_WO;
}

void GlRenderer::SetVisible(int instance, bool visible) {
  CheckInstance(instance, "Renderer::SetVisible");
  instances_[instance].visible = visible;
}

void GlRenderer::DestroyScene() {
  for (const GpuMesh& m : meshes_) {
    glDeleteVertexArrays(1, &m.vertex_array);
    const GLuint buffers[2] = {m.vertex_buffer, m.index_buffer};
    glDeleteBuffers(2, buffers);
  }
  if (!textures_.empty()) glDeleteTextures(static_cast<GLsizei>(textures_.size()), textures_.data());
  meshes_.clear();
  textures_.clear();
  instances_.clear();
}

void GlRenderer::ClearScene() {
  MakeCurrent();
  DestroyScene();
  CheckGl("Renderer::ClearScene");
}

void GlRenderer::Render(const Intrinsics& K, const Eigen::Isometry3d& X_WC, const RenderSettings& settings,
                        CameraImage* out) {
  if (out == nullptr) throw std::invalid_argument("Renderer::Render: out is null");
  if (K.width <= 0 || K.height <= 0 || !(K.fx > 0.0) || !(K.fy > 0.0) || !std::isfinite(K.cx) ||
      !std::isfinite(K.cy)) {
    throw std::invalid_argument(
        "Renderer::Render: intrinsics need width, height, fx, fy > 0 and finite cx, cy; got " +
        std::to_string(K.width) + "x" + std::to_string(K.height) + ", fx " + std::to_string(K.fx) + ", fy " +
        std::to_string(K.fy));
  }
  if (K.width > max_size_ || K.height > max_size_) {
    throw std::invalid_argument("Renderer::Render: image " + std::to_string(K.width) + "x" +
                                std::to_string(K.height) + " exceeds GL_MAX_RENDERBUFFER_SIZE " +
                                std::to_string(max_size_));
  }
  if (!(settings.near_m > 0.0) || !(settings.far_m > settings.near_m) || !std::isfinite(settings.far_m)) {
    throw std::invalid_argument("Renderer::Render: need 0 < near_m < far_m < inf, got near_m " +
                                std::to_string(settings.near_m) + ", far_m " +
                                std::to_string(settings.far_m));
  }
  out->intrinsics = K;
  out->X_WC = X_WC;
  const size_t pixels = static_cast<size_t>(K.width) * K.height;
  if (!settings.rgb) out->rgb.clear();
  if (!settings.depth) out->depth_m.clear();
  if (!settings.segmentation) out->segmentation.clear();
  if (!settings.rgb && !settings.depth && !settings.segmentation) return;

  MakeCurrent();
  ResizeFramebuffer(K.width, K.height);
  const GLenum draw_buffers[3] = {settings.rgb ? GLenum{GL_COLOR_ATTACHMENT0} : GLenum{GL_NONE},
                                  settings.depth ? GLenum{GL_COLOR_ATTACHMENT1} : GLenum{GL_NONE},
                                  settings.segmentation ? GLenum{GL_COLOR_ATTACHMENT2} : GLenum{GL_NONE}};
  glDrawBuffers(3, draw_buffers);
  glViewport(0, 0, K.width, K.height);
  const Eigen::Vector4f background(settings.background_rgb.x(), settings.background_rgb.y(),
                                   settings.background_rgb.z(), 1.0f);
  const float no_hit_m = std::numeric_limits<float>::infinity();
  const GLint no_object = -1;
  const GLfloat far_depth = 1.0f;
  if (settings.rgb) glClearBufferfv(GL_COLOR, 0, background.data());
  if (settings.depth) glClearBufferfv(GL_COLOR, 1, &no_hit_m);
  if (settings.segmentation) glClearBufferiv(GL_COLOR, 2, &no_object);
  glClearBufferfv(GL_DEPTH, 0, &far_depth);

  glUseProgram(program_);
  const Eigen::Matrix4f P = ProjectionMatrix(K, settings.near_m, settings.far_m);
  glUniformMatrix4fv(u_P_, 1, GL_FALSE, P.data());
  const Eigen::Isometry3d X_CW = X_WC.inverse();
  Eigen::Vector3d to_light_C = -(X_CW.linear() * settings.light_direction_W);
  if (to_light_C.norm() > 0.0) to_light_C.normalize();
  glUniform3f(u_to_light_C_, to_light_C.x(), to_light_C.y(), to_light_C.z());
  glUniform1f(u_ambient_, static_cast<float>(settings.ambient));
  glUniform1f(u_diffuse_, static_cast<float>(settings.diffuse));
  for (const Instance& instance : instances_) {
    if (!instance.visible) continue;
    // Composed in double, so that far-away world coordinates do not cost float precision.
    const Eigen::Matrix4f X_CO = (X_CW * instance.X_WO).matrix().cast<float>();
    glUniformMatrix4fv(u_X_CO_, 1, GL_FALSE, X_CO.data());
    glUniform4fv(u_rgba_, 1, instance.material.rgba.data());
    glUniform1i(u_segmentation_id_, instance.segmentation_id);
    glUniform1i(u_textured_, instance.material.texture >= 0 ? 1 : 0);
    if (instance.material.texture >= 0) glBindTexture(GL_TEXTURE_2D, textures_[instance.material.texture]);
    const GpuMesh& mesh = meshes_[instance.mesh];
    glBindVertexArray(mesh.vertex_array);
    glDrawElements(GL_TRIANGLES, mesh.index_count, GL_UNSIGNED_INT, nullptr);
  }
  glBindVertexArray(0);

  // Read-back straight into the output vectors (resize() is a no-op when the size is unchanged). Colour
  // comes back as RGBA, the renderbuffer's own layout, then loses alpha here. On llvmpipe, GL_RGB
  // measured as fast (within noise) and GL_BGRA slower (a swizzle: +40% per frame at 128x128).
  if (settings.rgb) {
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glReadPixels(0, 0, K.width, K.height, GL_RGBA, GL_UNSIGNED_BYTE, rgba_.data());
    out->rgb.resize(pixels * 3);
    for (size_t i = 0; i < pixels; ++i) {
      out->rgb[3 * i] = rgba_[4 * i];
      out->rgb[3 * i + 1] = rgba_[4 * i + 1];
      out->rgb[3 * i + 2] = rgba_[4 * i + 2];
    }
  }
  if (settings.depth) {
    out->depth_m.resize(pixels);
    glReadBuffer(GL_COLOR_ATTACHMENT1);
    glReadPixels(0, 0, K.width, K.height, GL_RED, GL_FLOAT, out->depth_m.data());
  }
  if (settings.segmentation) {
    out->segmentation.resize(pixels);
    glReadBuffer(GL_COLOR_ATTACHMENT2);
    glReadPixels(0, 0, K.width, K.height, GL_RED_INTEGER, GL_INT, out->segmentation.data());
  }
}

std::string PlatformOverride(const RendererOptions& options) {
  const char* env = std::getenv("DIFFTOP_EGL_PLATFORM");
  return (env != nullptr && env[0] != '\0') ? std::string(env) : options.egl_platform;
}

}  // namespace

bool RendererOptions::IsValid(std::string* error) const {
  if (egl_platform != "auto" && egl_platform != "surfaceless" && egl_platform != "device") {
    if (error != nullptr) {
      *error = "egl_platform '" + egl_platform + "' is not one of: auto, surfaceless, device";
    }
    return false;
  }
  if (device_index < -1) {
    if (error != nullptr) *error = "device_index " + std::to_string(device_index) + " must be >= -1";
    return false;
  }
  return true;
}

std::unique_ptr<Renderer> Renderer::Create(const RendererOptions& options_in) {
  RendererOptions options = options_in;
  options.egl_platform = PlatformOverride(options_in);
  std::string error;
  if (!options.IsValid(&error)) {
    const bool from_env = options.egl_platform != options_in.egl_platform;
    throw std::runtime_error("Renderer::Create: " + error +
                             (from_env ? " (from $DIFFTOP_EGL_PLATFORM)" : ""));
  }
  const char* client_extensions = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  std::vector<EglTarget> targets;
  std::string tried;
  const auto note = [&tried](const std::string& line) { tried += "\n  - " + line; };
  if (client_extensions == nullptr) {
    note("EGL client extensions are unavailable (libEGL without EGL_EXT_client_extensions: no EGL driver)");
  }
  const bool want_device = options.egl_platform != "surfaceless";
  const bool want_surfaceless = options.egl_platform != "device";
  DeviceList devices;
  if (want_device && client_extensions != nullptr) {
    devices = ListDevices(client_extensions);
    if (!devices.problem.empty()) note("device platform: " + devices.problem);
  }
  const bool have_surfaceless = HasExtension(client_extensions, "EGL_MESA_platform_surfaceless");
  if (want_surfaceless && client_extensions != nullptr && !have_surfaceless) {
    note("surfaceless: EGL_MESA_platform_surfaceless is missing (Mesa's libEGL_mesa is not installed)");
  }
  const EglTarget surfaceless{"surfaceless", EGL_PLATFORM_SURFACELESS_MESA, nullptr};
  if (options.egl_platform == "auto") {
    targets = devices.hardware;
    if (have_surfaceless) targets.push_back(surfaceless);
    targets.insert(targets.end(), devices.software.begin(), devices.software.end());
  } else if (options.egl_platform == "surfaceless") {
    if (have_surfaceless) targets.push_back(surfaceless);
  } else {
    std::vector<EglTarget> all = devices.hardware;
    all.insert(all.end(), devices.software.begin(), devices.software.end());
    for (const EglTarget& t : all) {
      if (options.device_index < 0 || t.device_index == options.device_index) targets.push_back(t);
    }
    if (options.device_index >= 0 && targets.empty()) {
      note("device_index " + std::to_string(options.device_index) + " is out of range (" +
           std::to_string(all.size()) + " EGL devices)");
    }
  }
  for (const EglTarget& target : targets) {
    try {
      return std::make_unique<GlRenderer>(target);
    } catch (const std::runtime_error& e) {
      note(target.name + ": " + e.what());
    }
  }
  throw std::runtime_error("Renderer::Create: no OpenGL 3.3 core context through EGL (egl_platform '" +
                           options.egl_platform + "'). Tried:" + tried + "\n" + kFixHint);
}

}  // namespace difftop
