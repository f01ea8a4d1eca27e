#include "rivulet/render.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <thread>
#include <unordered_set>

#include "render/gl_context.h"
#include "rivulet/collide.h"

namespace rivulet {

namespace {

using Mat4 = std::array<float, 16>;  // column-major

Mat4 multiply(const Mat4& a, const Mat4& b) {
  Mat4 r{};
  for (int c = 0; c < 4; ++c)
    for (int rr = 0; rr < 4; ++rr) {
      float s = 0;
      for (int k = 0; k < 4; ++k) s += a[k * 4 + rr] * b[c * 4 + k];
      r[c * 4 + rr] = s;
    }
  return r;
}

Mat4 look_at(Vec3 eye, Vec3 at, Vec3 up) {
  const Vec3 f = normalize(at - eye), s = normalize(cross(f, up)), u = cross(s, f);
  return {s.x, u.x, -f.x, 0, s.y, u.y, -f.y, 0, s.z, u.z, -f.z, 0, -dot(s, eye), -dot(u, eye), dot(f, eye), 1};
}

Mat4 orthographic(float half, float znear, float zfar) {
  return {1 / half, 0, 0, 0, 0, 1 / half, 0, 0, 0, 0, -2 / (zfar - znear), 0, 0, 0, -(zfar + znear) / (zfar - znear), 1};
}

Mat4 perspective(float fov_rad, float aspect, float znear, float zfar) {
  const float f = 1.0f / std::tan(0.5f * fov_rad);
  return {f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (zfar + znear) / (znear - zfar), -1,
          0, 0, 2 * zfar * znear / (znear - zfar), 0};
}

const char* kTerrainVs = R"(#version 450 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 nrm;
uniform mat4 mvp;
out vec3 v_pos;
out vec3 v_nrm;
void main() { v_pos = pos; v_nrm = nrm; gl_Position = mvp * vec4(pos, 1.0); }
)";

// Elevation ramp (low green, brown, grey rock, snow), steep slopes as rock, hill
// shading by the sun with a sky ambient.
const char* kTerrainFs = R"(#version 450 core
in vec3 v_pos;
in vec3 v_nrm;
uniform vec2 zrange;
uniform vec3 sun;
uniform sampler2D wet;  // 1 where water has been (the wet map), on the terrain's samples
uniform sampler2DShadow shadow_map;  // the terrain's depth seen from the sun
uniform mat4 light_mvp;
uniform float shadows;  // 1: cast shadows; 0: none
uniform vec4 wet_grid;  // its texture coordinate: (x, y) * wet_grid.xy + wet_grid.zw
out vec4 colour;
void main() {
  vec3 n = normalize(v_nrm);
  float e = clamp((v_pos.z - zrange.x) / max(zrange.y - zrange.x, 1e-3), 0.0, 1.0);
  vec3 low = vec3(0.33, 0.45, 0.22), mid = vec3(0.52, 0.44, 0.30), high = vec3(0.60, 0.58, 0.55), snow = vec3(0.93);
  vec3 c = e < 0.45 ? mix(low, mid, e / 0.45) : e < 0.85 ? mix(mid, high, (e - 0.45) / 0.4) : mix(high, snow, (e - 0.85) / 0.15);
  float steep = smoothstep(0.55, 0.85, 1.0 - n.z);
  c = mix(c, vec3(0.45, 0.42, 0.40), steep);
  // Ground the water has run over stays darker, as wet soil does.
  float w = texture(wet, v_pos.xy * wet_grid.xy + wet_grid.zw).r;
  c *= mix(1.0, 0.62, w);
  // Shadow: whether the sun sees the point, the comparison filtered linearly over the
  // 2 x 2 texels around it (soft edges).
  float lit = 1.0;
  if (shadows > 0.0) {
    vec4 lp = light_mvp * vec4(v_pos, 1.0);
    vec3 q = lp.xyz / lp.w * 0.5 + 0.5;
    if (all(greaterThan(q, vec3(0.0))) && all(lessThan(q, vec3(1.0)))) {
      lit = texture(shadow_map, vec3(q.xy, q.z - 0.002));
    }
  }
  float light = 0.35 + 0.75 * max(dot(n, sun), 0.0) * lit;
  colour = vec4(c * light, 1.0);
}
)";

// Depth only: the shadow map's pass.
const char* kShadowVs = R"(#version 450 core
layout(location = 0) in vec3 pos;
uniform mat4 mvp;
void main() { gl_Position = mvp * vec4(pos, 1.0); }
)";
const char* kShadowFs = R"(#version 450 core
void main() {}
)";

const char* kWaterVs = R"(#version 450 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 nrm;
layout(location = 2) in vec2 depth_cls;  // depth over the terrain (m), vertex class
layout(location = 3) in vec2 vel;        // surface velocity (m/s)
uniform mat4 mvp;
uniform float lift;
out vec3 v_pos;
out vec3 v_nrm;
out float v_depth;
out vec2 v_vel;
void main() {
  v_vel = vel;
  // Lifted a little where it nearly meets the terrain: no flicker through it.
  float up = lift * (1.0 - smoothstep(0.0, 4.0 * lift, depth_cls.x));
  v_pos = pos + vec3(0.0, 0.0, up);
  v_nrm = nrm;
  v_depth = depth_cls.x;
  gl_Position = mvp * vec4(v_pos, 1.0);
}
)";

const char* kWaterFs = R"(#version 450 core
in vec3 v_pos;
in vec3 v_nrm;
in float v_depth;
in vec2 v_vel;
uniform vec3 eye;
uniform vec3 sun;
uniform float depth_scale;
uniform float streak_scale;  // m; 0: no streaks
uniform float time;
uniform float wave_amp;      // slope of the procedural waves; 0: none
uniform float foam;          // 1: foam on fast water; 0: none
out vec4 colour;
float hash(vec2 p) { return fract(sin(dot(p, vec2(127.1, 311.7))) * 43758.5453); }
float noise(vec2 p) {
  vec2 i = floor(p), f = fract(p), u = f * f * (3.0 - 2.0 * f);
  return mix(mix(hash(i), hash(i + vec2(1, 0)), u.x), mix(hash(i + vec2(0, 1)), hash(i + vec2(1, 1)), u.x), u.y);
}
void main() {
  if (v_depth <= 0.0) discard;
  vec3 n = normalize(v_nrm);
  if (wave_amp > 0.0) {
    // Procedural gravity waves: a few trains whose frequencies follow deep-water
    // dispersion, omega = sqrt(g k), tilting the normal by their slopes.
    vec2 g = vec2(0.0);
    for (int w = 0; w < 4; ++w) {
      float ang = 0.7 + 1.9 * float(w);
      vec2 d = vec2(cos(ang), sin(ang));
      float kw = 6.2831853 / (depth_scale * (1.5 + float(w)));
      float ph = kw * dot(v_pos.xy, d) - sqrt(9.81 * kw) * time;
      g += d * cos(ph) / (1.0 + float(w));
    }
    n = normalize(n + vec3(-wave_amp * g, 0.0));
  }
  vec3 view = normalize(eye - v_pos);
  float k = 1.0 - exp(-v_depth / depth_scale);
  vec3 water = mix(vec3(0.25, 0.62, 0.68), vec3(0.03, 0.17, 0.36), k);
  float fresnel = 0.04 + 0.96 * pow(1.0 - max(dot(n, view), 0.0), 5.0);
  vec3 sky = vec3(0.62, 0.75, 0.90);
  vec3 h = normalize(view + sun);
  float spec = pow(max(dot(n, h), 0.0), 120.0);
  vec3 base = water * (0.55 + 0.45 * max(dot(n, sun), 0.0));
  // Streaks along the surface velocity: noise stretched 16:1 along the flow and
  // carried with it, so that its grain shows where and how fast the water moves
  // (line integral convolution of noise along locally straight streamlines).
  float speed = length(v_vel);
  if (streak_scale > 0.0 && speed > 1e-3) {
    vec2 dir = v_vel / speed, perp = vec2(-dir.y, dir.x);
    float along = (dot(v_pos.xy, dir) - time * speed) / (8.0 * streak_scale);
    float across = dot(v_pos.xy, perp) / (0.5 * streak_scale);
    float st = 0.65 * noise(vec2(along, across)) + 0.35 * noise(vec2(2.0 * along, 2.0 * across) + 17.0);
    base *= mix(1.0, 0.6 + 0.8 * st, smoothstep(0.05, 1.5, speed));
  }
  vec3 c = mix(base, sky, fresnel) + vec3(spec);
  // Foam where the flow is supercritical (Froude number u / sqrt(g d) above 1.5, where
  // water breaks): patches of noise carried with the flow, whiter the faster.
  if (foam > 0.0 && speed > 1e-3) {
    float fr = speed / sqrt(9.81 * max(v_depth, 1e-3));
    vec2 dir = v_vel / speed;
    vec2 q = vec2(dot(v_pos.xy, dir) - time * speed, dot(v_pos.xy, vec2(-dir.y, dir.x))) / max(depth_scale, 1e-3);
    float blot = smoothstep(0.45, 0.75, noise(q * 1.7) * 0.7 + noise(q * 4.1 + 5.0) * 0.3);
    float f = foam * smoothstep(1.5, 3.0, fr) * blot;
    c = mix(c, vec3(0.93, 0.96, 0.98), 0.8 * f);
  }
  colour = vec4(c, mix(0.55, 0.92, k));
}
)";

const char* kPointVs = R"(#version 450 core
layout(location = 0) in vec4 pos_r;
layout(location = 1) in vec4 rgb_;
uniform mat4 mvp;
uniform float px_per_m;
out vec4 v_rgb;
void main() {
  gl_Position = mvp * vec4(pos_r.xyz, 1.0);
  gl_PointSize = clamp(2.0 * pos_r.w * px_per_m / gl_Position.w, 2.0, 32.0);
  v_rgb = rgb_;
}
)";

// A sprite's alpha below 1 makes it soft: its opacity falls to 0 at its rim (spray).
const char* kPointFs = R"(#version 450 core
in vec4 v_rgb;
out vec4 colour;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(d, d);
  if (r2 > 1.0) discard;
  float a = v_rgb.a < 1.0 ? v_rgb.a * (1.0 - r2) : 1.0;
  colour = vec4(v_rgb.rgb * (0.7 + 0.3 * (1.0 - r2)), a);
}
)";

// The mesh VAOs: position and normal, then `extra` floats (depth and class, the water's
// velocity), from one buffer with its index buffer.
void create_mesh_vao(GLuint& vao, GLuint& vbo, GLuint& ibo, int extra) {
  glCreateVertexArrays(1, &vao);
  glCreateBuffers(1, &vbo);
  glCreateBuffers(1, &ibo);
  const int stride = (6 + extra) * sizeof(float);
  glVertexArrayVertexBuffer(vao, 0, vbo, 0, stride);
  glVertexArrayElementBuffer(vao, ibo);
  for (int a = 0; a < (extra ? 3 : 2); ++a) {
    glEnableVertexArrayAttrib(vao, a);
    glVertexArrayAttribFormat(vao, a, a == 2 ? 2 : 3, GL_FLOAT, GL_FALSE, a * 3 * sizeof(float));
    glVertexArrayAttribBinding(vao, a, 0);
  }
}

}  // namespace

struct Renderer::Impl {
  gl::Context ctx;
  RenderSettings s;
  std::string renderer;
  // fbo is drawn into: multisampled (colour_ms, depth_ms) when samples > 1, resolved
  // into resolve_fbo's colour texture for reading; else colour and depth directly.
  GLuint fbo = 0, colour = 0, depth = 0, resolve_fbo = 0, colour_ms = 0, depth_ms = 0;
  int samples = 1;
  void delete_target();
  GLuint terrain_prog = 0, water_prog = 0, point_prog = 0;
  GLuint terrain_vao = 0, terrain_vbo = 0, terrain_ibo = 0, water_vao = 0, water_vbo = 0, water_ibo = 0;
  GLuint point_vao = 0, point_vbo = 0;
  GLuint wall_vao = 0, wall_vbo = 0, wall_ibo = 0;
  GLsizei terrain_count = 0, wall_count = 0;
  const Heightfield* terrain = nullptr;
  Mat4 mvp{};
  Vec3 eye{}, target{}, sun{};
  float zlo = 0, zhi = 1, scale = 1;
  std::vector<float> water_v, point_v;
  std::vector<uint32_t> water_i, quads;
  std::unordered_set<uint32_t> drawn;  // the quads drawn as surface this frame
  size_t sprites = 0;  // spray sprites in the last frame
  std::vector<float> place_v;  // the places' dots (set_places)
  std::vector<float> wall_v;   // the walls' vertices as last uploaded
  // The wet map: 255 on the terrain's samples the drawn water has covered, in wet_tex.
  std::vector<uint8_t> wet;
  GLuint wet_tex = 0;
  bool wet_dirty = false;
  void create_wet_map();
  // The shadow map: the terrain and walls from the sun, redrawn when the walls change.
  GLuint shadow_tex = 0, shadow_fbo = 0, shadow_prog = 0;
  Mat4 light_mvp{};
  void create_shadow_map();
  void draw_shadow_map();
  void mark_wet();

  // Setup, in the constructor's order.
  void create_target();
  void create_terrain_mesh(const Heightfield& t);
  void create_vertex_arrays();
  void frame_camera(const Heightfield& t);
  // One frame, in draw()'s order.
  void begin_frame();
  void draw_terrain();
  void draw_points();
  void draw_sprites(const std::vector<float>& v);
  void build_places(const std::vector<PlaceSettings>& places, const Heightfield& t);
  void draw_particles(const Particles& p);
  void build_water(const Carpet& carpet);
  // mask: every water fragment white (the water mask's pass), not shaded and blended.
  void draw_water(const Carpet& carpet, float time, bool mask = false);
  void read_pixels(std::vector<uint8_t>& rgb) const;
};

// The framebuffer drawn into: colour and depth at the image size.
void Renderer::Impl::create_target() {
  GLint max_samples = 1;
  glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
  const bool software = renderer.find("llvmpipe") != std::string::npos || renderer.find("softpipe") != std::string::npos;
  samples = std::clamp(s.samples > 0 ? s.samples : (software ? 1 : 4), 1, std::max(1, static_cast<int>(max_samples)));
  glCreateTextures(GL_TEXTURE_2D, 1, &colour);
  glTextureStorage2D(colour, 1, GL_RGBA8, s.width, s.height);
  if (samples > 1) {
    // Multisample anti-aliasing: drawn into renderbuffers of `samples` samples a pixel,
    // resolved into `colour` before reading.
    glCreateRenderbuffers(1, &colour_ms);
    glNamedRenderbufferStorageMultisample(colour_ms, samples, GL_RGBA8, s.width, s.height);
    glCreateRenderbuffers(1, &depth_ms);
    glNamedRenderbufferStorageMultisample(depth_ms, samples, GL_DEPTH_COMPONENT32F, s.width, s.height);
    glCreateFramebuffers(1, &fbo);
    glNamedFramebufferRenderbuffer(fbo, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_ms);
    glNamedFramebufferRenderbuffer(fbo, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_ms);
    glCreateFramebuffers(1, &resolve_fbo);
    glNamedFramebufferTexture(resolve_fbo, GL_COLOR_ATTACHMENT0, colour, 0);
  } else {
    glCreateTextures(GL_TEXTURE_2D, 1, &depth);
    glTextureStorage2D(depth, 1, GL_DEPTH_COMPONENT32F, s.width, s.height);
    glCreateFramebuffers(1, &fbo);
    glNamedFramebufferTexture(fbo, GL_COLOR_ATTACHMENT0, colour, 0);
    glNamedFramebufferTexture(fbo, GL_DEPTH_ATTACHMENT, depth, 0);
  }
  if (glCheckNamedFramebufferStatus(fbo, GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE ||
      (resolve_fbo && glCheckNamedFramebufferStatus(resolve_fbo, GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE))
    throw UserError("render", "the framebuffer is not complete on " + renderer);
}

void Renderer::Impl::delete_target() {
  for (GLuint* f : {&fbo, &resolve_fbo})
    if (*f) glDeleteFramebuffers(1, f), *f = 0;
  for (GLuint* t : {&colour, &depth})
    if (*t) glDeleteTextures(1, t), *t = 0;
  for (GLuint* b : {&colour_ms, &depth_ms})
    if (*b) glDeleteRenderbuffers(1, b), *b = 0;
}

// The terrain mesh: one vertex per sample, with its normal.
// The gradient of the Catmull-Rom bicubic surface through the samples at (x, y): smooth
// across cell edges, where the bilinear surface's normal jumps; for shading only.
static void smooth_gradient(const Heightfield& t, double x, double y, double& gx, double& gy) {
  const double fi = std::clamp((x - t.x0()) / t.dx(), 0.0, double(t.nx() - 1));
  const double fj = std::clamp((y - t.y0()) / t.dy(), 0.0, double(t.ny() - 1));
  const int i = std::min(t.nx() - 2, static_cast<int>(fi)), j = std::min(t.ny() - 2, static_cast<int>(fj));
  const double u = fi - i, v = fj - j;
  auto at = [&](int a, int b) {
    return double(t.at(std::clamp(a, 0, t.nx() - 1), std::clamp(b, 0, t.ny() - 1)));
  };
  // Catmull-Rom weights and their derivatives at s in [0, 1].
  auto w = [](double s, double out[4], double d[4]) {
    const double s2 = s * s, s3 = s2 * s;
    out[0] = 0.5 * (-s3 + 2 * s2 - s), out[1] = 0.5 * (3 * s3 - 5 * s2 + 2);
    out[2] = 0.5 * (-3 * s3 + 4 * s2 + s), out[3] = 0.5 * (s3 - s2);
    d[0] = 0.5 * (-3 * s2 + 4 * s - 1), d[1] = 0.5 * (9 * s2 - 10 * s);
    d[2] = 0.5 * (-9 * s2 + 8 * s + 1), d[3] = 0.5 * (3 * s2 - 2 * s);
  };
  double wu[4], du[4], wv[4], dv[4];
  w(u, wu, du);
  w(v, wv, dv);
  gx = gy = 0;
  for (int b = 0; b < 4; ++b)
    for (int a = 0; a < 4; ++a) {
      const double h = at(i - 1 + a, j - 1 + b);
      gx += du[a] * wv[b] * h;
      gy += wu[a] * dv[b] * h;
    }
  gx /= t.dx(), gy /= t.dy();
}

// The terrain mesh: the simulated (bilinear) surface, each cell cut into f x f quads so
// that a coarse model is drawn as the surface it is, not two triangles a cell; the
// normals those of the smooth bicubic surface through the samples.
void Renderer::Impl::create_terrain_mesh(const Heightfield& t) {
  const int f = std::clamp(128 / std::max(1, std::max(t.nx(), t.ny())), 1, 8);
  const int nx = (t.nx() - 1) * f + 1, ny = (t.ny() - 1) * f + 1;
  std::vector<float> v;
  v.reserve(static_cast<size_t>(nx) * ny * 6);
  zlo = t.min_height();
  zhi = t.max_height();
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const double x = t.x0() + double(i) / f * t.dx(), y = t.y0() + double(j) / f * t.dy();
      double gx = 0, gy = 0;
      smooth_gradient(t, x, y, gx, gy);
      const Vec3 n = normalize(Vec3{static_cast<float>(-gx), static_cast<float>(-gy), 1.0f});
      const float z = (i % f == 0 && j % f == 0) ? t.at(i / f, j / f) : t.height(static_cast<float>(x), static_cast<float>(y));
      v.insert(v.end(), {static_cast<float>(x), static_cast<float>(y), std::max(z, zlo), n.x, n.y, n.z});
    }
  std::vector<uint32_t> idx;
  idx.reserve(static_cast<size_t>(nx - 1) * (ny - 1) * 6);
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const uint32_t a = static_cast<uint32_t>(j * nx + i), b = a + 1, c = a + static_cast<uint32_t>(nx), e = c + 1;
      idx.insert(idx.end(), {a, b, e, a, e, c});
    }
  terrain_count = static_cast<GLsizei>(idx.size());
  create_mesh_vao(terrain_vao, terrain_vbo, terrain_ibo, 0);
  glNamedBufferData(terrain_vbo, static_cast<GLsizeiptr>(v.size() * sizeof(float)), v.data(), GL_STATIC_DRAW);
  glNamedBufferData(terrain_ibo, static_cast<GLsizeiptr>(idx.size() * sizeof(uint32_t)), idx.data(), GL_STATIC_DRAW);
}

// The VAOs filled later: walls, water and point sprites.
void Renderer::Impl::create_vertex_arrays() {
  create_mesh_vao(wall_vao, wall_vbo, wall_ibo, 0);
  create_mesh_vao(water_vao, water_vbo, water_ibo, 4);
  // The water's fourth attribute, the surface velocity, follows depth and class.
  glEnableVertexArrayAttrib(water_vao, 3);
  glVertexArrayAttribFormat(water_vao, 3, 2, GL_FLOAT, GL_FALSE, 8 * sizeof(float));
  glVertexArrayAttribBinding(water_vao, 3, 0);
  glCreateVertexArrays(1, &point_vao);
  glCreateBuffers(1, &point_vbo);
  glVertexArrayVertexBuffer(point_vao, 0, point_vbo, 0, 8 * sizeof(float));
  for (int a = 0; a < 2; ++a) {
    glEnableVertexArrayAttrib(point_vao, a);
    glVertexArrayAttribFormat(point_vao, a, 4, GL_FLOAT, GL_FALSE, a * 4 * sizeof(float));
    glVertexArrayAttribBinding(point_vao, a, 0);
  }
}

// The camera (eye, target): as set, or framing the terrain from the south-south-east at
// 35 degrees. Sets scale to the radius of the terrain's bounding sphere.
void Renderer::Impl::frame_camera(const Heightfield& t) {
  const float cx = static_cast<float>(0.5 * (t.x0() + t.x1())), cy = static_cast<float>(0.5 * (t.y0() + t.y1()));
  const float ex = static_cast<float>(t.x1() - t.x0()), ey = static_cast<float>(t.y1() - t.y0());
  const float radius = 0.5f * std::sqrt(ex * ex + ey * ey + (zhi - zlo) * (zhi - zlo));
  scale = radius;
  const float fov = s.camera.fov_deg * 3.14159265f / 180.0f;
  target = {cx, cy, 0.5f * (zlo + zhi)};
  if (s.camera.set) {
    eye = s.camera.position;
    target = s.camera.target;
  } else {
    const float dist = radius / std::sin(0.5f * fov) * 0.72f;
    const float el = 35.0f * 3.14159265f / 180.0f, az = -55.0f * 3.14159265f / 180.0f;
    eye = target + dist * Vec3{std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
  }
}

Renderer::Renderer(const Heightfield& t, const RenderSettings& s) : d_(new Impl) {
  Impl& d = *d_;
  if (s.width < 16 || s.height < 16 || s.width > 8192 || s.height > 8192)
    throw UserError("render", "expected an image size in 16 .. 8192 pixels");
  if (!s.use_current_context && !d.ctx.open())
    throw UserError("render", d.ctx.error + ": " + gl::kInstall + "; or run with --no-render");
  d.s = s;
  d.renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  d.create_target();
  d.terrain_prog = gl::program(kTerrainVs, kTerrainFs);
  d.water_prog = gl::program(kWaterVs, kWaterFs);
  d.point_prog = gl::program(kPointVs, kPointFs);
  d.create_terrain_mesh(t);
  d.terrain = &t;
  d.create_wet_map();
  d.create_vertex_arrays();
  d.frame_camera(t);
  d.sun = normalize(Vec3{-0.4f, -0.5f, 0.75f});
  set_camera(d.eye, d.target);
  glEnable(GL_PROGRAM_POINT_SIZE);
  d.create_shadow_map();  // needs the terrain's mesh, its vertex array and the sun
}

Renderer::~Renderer() {
  Impl& d = *d_;
  // Its own context current first: another renderer made since may hold the current
  // one, whose objects have the same names.
  if (!d.s.use_current_context && d.ctx.context != EGL_NO_CONTEXT)
    eglMakeCurrent(d.ctx.display, EGL_NO_SURFACE, EGL_NO_SURFACE, d.ctx.context);
  if (d.ctx.context != EGL_NO_CONTEXT || d.s.use_current_context) {
    for (GLuint p : {d.terrain_prog, d.water_prog, d.point_prog}) glDeleteProgram(p);
    for (GLuint b : {d.terrain_vbo, d.terrain_ibo, d.water_vbo, d.water_ibo, d.point_vbo, d.wall_vbo, d.wall_ibo}) glDeleteBuffers(1, &b);
    for (GLuint a : {d.terrain_vao, d.water_vao, d.point_vao, d.wall_vao}) glDeleteVertexArrays(1, &a);
    d.delete_target();
    glDeleteTextures(1, &d.wet_tex);
    glDeleteTextures(1, &d.shadow_tex);
    glDeleteFramebuffers(1, &d.shadow_fbo);
    glDeleteProgram(d.shadow_prog);
  }
  d.ctx.close();
}

void Renderer::set_camera(Vec3 eye, Vec3 target) {
  Impl& d = *d_;
  d.eye = eye;
  d.target = target;
  const float dist = std::max(1e-3f, std::sqrt(dot(eye - target, eye - target)));
  const float fov = d.s.camera.fov_deg * 3.14159265f / 180.0f;
  // Looking straight down needs another up vector.
  const Vec3 f = normalize(target - eye);
  const Vec3 up = std::abs(f.z) > 0.999f ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
  const Mat4 view = look_at(eye, target, up);
  const Mat4 proj = perspective(fov, float(d.s.width) / d.s.height, std::max(0.01f, 0.01f * dist), 10.0f * (dist + d.scale));
  d.mvp = multiply(proj, view);
}

void Renderer::set_places(const std::vector<PlaceSettings>& places) {
  if (!d_->s.use_current_context) eglMakeCurrent(d_->ctx.display, EGL_NO_SURFACE, EGL_NO_SURFACE, d_->ctx.context);
  d_->build_places(places, *d_->terrain);
}

void Renderer::resize(int width, int height) {
  if (width < 16 || height < 16 || width > 8192 || height > 8192)
    throw UserError("render", "image size " + std::to_string(width) + " x " + std::to_string(height) +
                                  " is out of range; expected [16, 8192]");
  Impl& d = *d_;
  if (width == d.s.width && height == d.s.height) return;
  if (!d.s.use_current_context) eglMakeCurrent(d.ctx.display, EGL_NO_SURFACE, EGL_NO_SURFACE, d.ctx.context);
  d.delete_target();
  d.s.width = width, d.s.height = height;
  d.create_target();
  set_camera(d.eye, d.target);  // the new aspect
}

Vec3 Renderer::eye() const { return d_->eye; }
Vec3 Renderer::target() const { return d_->target; }
RenderSettings& Renderer::settings() { return d_->s; }

bool Renderer::ray(float px, float py, Vec3& origin, Vec3& dir) const {
  // Inverse of the view-projection by solving for two points on the pixel's ray:
  // the camera position and the point one unit along its direction.
  const Impl& d = *d_;
  const float fov = d.s.camera.fov_deg * 3.14159265f / 180.0f;
  const Vec3 f = normalize(d.target - d.eye);
  const Vec3 up = std::abs(f.z) > 0.999f ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
  const Vec3 r = normalize(cross(f, up)), u = cross(r, f);
  const float t = std::tan(0.5f * fov), aspect = float(d.s.width) / d.s.height;
  const float nx = (2.0f * px / d.s.width - 1.0f) * t * aspect, ny = (1.0f - 2.0f * py / d.s.height) * t;
  origin = d.eye;
  dir = normalize(f + nx * r + ny * u);
  return true;
}

int Renderer::width() const { return d_->s.width; }
size_t Renderer::last_quads() const { return d_->quads.size(); }

CarpetView Renderer::frustum() const {
  // The planes of clip space, w +/- x, w +/- y, w +/- z, from the rows of the matrix
  // (Gribb and Hartmann).
  const Mat4& m = d_->mvp;
  auto row = [&](int r) { return std::array<float, 4>{m[r], m[4 + r], m[8 + r], m[12 + r]}; };
  const auto w = row(3);
  CarpetView v;
  v.planes = 6;
  for (int r = 0; r < 3; ++r) {
    const auto a = row(r);
    for (int k = 0; k < 4; ++k) {
      v.plane[2 * r][k] = w[k] + a[k];
      v.plane[2 * r + 1][k] = w[k] - a[k];
    }
  }
  return v;
}
int Renderer::height() const { return d_->s.height; }
std::string Renderer::renderer() const { return d_->renderer; }

bool Renderer::project(Vec3 w, float& px, float& py) const {
  const Mat4& m = d_->mvp;
  const float x = m[0] * w.x + m[4] * w.y + m[8] * w.z + m[12];
  const float y = m[1] * w.x + m[5] * w.y + m[9] * w.z + m[13];
  const float ww = m[3] * w.x + m[7] * w.y + m[11] * w.z + m[15];
  if (ww <= 0) return false;
  px = (x / ww * 0.5f + 0.5f) * d_->s.width;
  py = (1.0f - (y / ww * 0.5f + 0.5f)) * d_->s.height;
  return true;
}

void Renderer::set_walls(const std::vector<DamSettings>& dams, double t) {
  Impl& d = *d_;
  if (!d.s.use_current_context) eglMakeCurrent(d.ctx.display, EGL_NO_SURFACE, EGL_NO_SURFACE, d.ctx.context);
  const Heightfield& tr = *d.terrain;
  std::vector<float> v;
  std::vector<uint32_t> idx;
  // One box per piece of each segment: pieces short enough to follow the ground and to
  // show a breach gap's edges.
  const float piece = static_cast<float>(0.5 * std::min(tr.dx(), tr.dy()));
  auto quad = [&](Vec3 a, Vec3 b, Vec3 c, Vec3 e, Vec3 n) {
    const uint32_t base = static_cast<uint32_t>(v.size() / 6);
    for (const Vec3& q : {a, b, c, e}) v.insert(v.end(), {q.x, q.y, q.z, n.x, n.y, n.z});
    idx.insert(idx.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  };
  for (const DamSettings& dam : dams) {
    double along = 0;
    const float half = static_cast<float>(0.5 * dam.thickness);
    for (size_t s = 1; s < dam.line.size(); ++s) {
      const float ax = static_cast<float>(dam.line[s - 1][0]), ay = static_cast<float>(dam.line[s - 1][1]);
      const float ex = static_cast<float>(dam.line[s][0]) - ax, ey = static_cast<float>(dam.line[s][1]) - ay;
      const float len = std::sqrt(ex * ex + ey * ey);
      const float ux = ex / len, uy = ey / len, nx = -uy * half, ny = ux * half;
      int pieces = std::max(1, static_cast<int>(std::ceil(len / piece)));
      if (dam.breach && dam.breach_width > 0)
        pieces = std::max(pieces, static_cast<int>(std::ceil(4 * len / dam.breach_width)));
      for (int k = 0; k < pieces; ++k) {
        const float u0 = len * k / pieces, u1 = len * (k + 1) / pieces;
        const float top = static_cast<float>(dam_top(dam, along + 0.5 * (u0 + u1), t));
        const float x0 = ax + ux * u0, y0 = ay + uy * u0, x1 = ax + ux * u1, y1 = ay + uy * u1;
        float ground = std::min(tr.height(x0, y0), tr.height(x1, y1));
        ground = std::min({ground, tr.height(x0 + nx, y0 + ny), tr.height(x0 - nx, y0 - ny),
                           tr.height(x1 + nx, y1 + ny), tr.height(x1 - nx, y1 - ny)}) - 1.0f;
        if (top <= ground + 1.0f) continue;  // open down to the ground here
        const Vec3 p00{x0 - nx, y0 - ny, ground}, p01{x0 + nx, y0 + ny, ground};
        const Vec3 p10{x1 - nx, y1 - ny, ground}, p11{x1 + nx, y1 + ny, ground};
        auto up = [&](Vec3 q) { return Vec3{q.x, q.y, top}; };
        const Vec3 side{-uy, ux, 0}, back{uy, -ux, 0}, fwd{ux, uy, 0}, rev{-ux, -uy, 0};
        quad(up(p00), up(p10), up(p11), up(p01), {0, 0, 1});  // top
        quad(p01, p11, up(p11), up(p01), side);
        quad(p10, p00, up(p00), up(p10), back);
        quad(p11, p10, up(p10), up(p11), fwd);
        quad(p00, p01, up(p01), up(p00), rev);
      }
      along += len;
    }
  }
  // The same walls as drawn: nothing to upload, no shadows to redraw (a dam without its
  // breach opening, every frame but those of the opening).
  if (v == d.wall_v && d.wall_count == static_cast<GLsizei>(idx.size())) return;
  d.wall_v = v;
  glNamedBufferData(d.wall_vbo, static_cast<GLsizeiptr>(v.size() * sizeof(float)), v.data(), GL_DYNAMIC_DRAW);
  glNamedBufferData(d.wall_ibo, static_cast<GLsizeiptr>(idx.size() * sizeof(uint32_t)), idx.data(), GL_DYNAMIC_DRAW);
  d.wall_count = static_cast<GLsizei>(idx.size());
  d.draw_shadow_map();  // the walls cast shadows as they stand now
}

void Renderer::Impl::begin_frame() {
  // The context may not be current (a window's context may have been in between).
  if (!s.use_current_context) eglMakeCurrent(ctx.display, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx.context);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glViewport(0, 0, s.width, s.height);
  // Sky.
  const float sky[4] = {0.70f, 0.80f, 0.92f, 1.0f};
  glClearNamedFramebufferfv(fbo, GL_COLOR, 0, sky);
  const float one = 1.0f;
  glClearNamedFramebufferfv(fbo, GL_DEPTH, 0, &one);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_BLEND);
}

// The shadow map: 2048 x 2048 depths of the terrain seen from the sun, orthographic over
// the terrain's bounding sphere; compared in the terrain's shader.
void Renderer::Impl::create_shadow_map() {
  const int n = 2048;
  glCreateTextures(GL_TEXTURE_2D, 1, &shadow_tex);
  glTextureStorage2D(shadow_tex, 1, GL_DEPTH_COMPONENT32F, n, n);
  glTextureParameteri(shadow_tex, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTextureParameteri(shadow_tex, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTextureParameteri(shadow_tex, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(shadow_tex, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTextureParameteri(shadow_tex, GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
  glTextureParameteri(shadow_tex, GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
  glCreateFramebuffers(1, &shadow_fbo);
  glNamedFramebufferTexture(shadow_fbo, GL_DEPTH_ATTACHMENT, shadow_tex, 0);
  glNamedFramebufferDrawBuffer(shadow_fbo, GL_NONE);
  shadow_prog = gl::program(kShadowVs, kShadowFs);
  const Heightfield& t = *terrain;
  const Vec3 c{static_cast<float>(0.5 * (t.x0() + t.x1())), static_cast<float>(0.5 * (t.y0() + t.y1())), 0.5f * (zlo + zhi)};
  const Vec3 light_eye = c + 2.0f * scale * sun;
  const Vec3 up = std::abs(sun.z) > 0.999f ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
  light_mvp = multiply(orthographic(1.05f * scale, 0.0f, 4.0f * scale), look_at(light_eye, c, up));
  draw_shadow_map();
}

void Renderer::Impl::draw_shadow_map() {
  if (!shadow_fbo) return;
  glBindFramebuffer(GL_FRAMEBUFFER, shadow_fbo);
  glViewport(0, 0, 2048, 2048);
  const float one = 1.0f;
  glClearNamedFramebufferfv(shadow_fbo, GL_DEPTH, 0, &one);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glEnable(GL_POLYGON_OFFSET_FILL);
  glPolygonOffset(2.0f, 4.0f);
  glUseProgram(shadow_prog);
  glUniformMatrix4fv(glGetUniformLocation(shadow_prog, "mvp"), 1, GL_FALSE, light_mvp.data());
  glBindVertexArray(terrain_vao);
  glDrawElements(GL_TRIANGLES, terrain_count, GL_UNSIGNED_INT, nullptr);
  if (wall_count > 0) {
    glBindVertexArray(wall_vao);
    glDrawElements(GL_TRIANGLES, wall_count, GL_UNSIGNED_INT, nullptr);
  }
  glDisable(GL_POLYGON_OFFSET_FILL);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glViewport(0, 0, s.width, s.height);
}

// The wet map's texture: one texel per terrain sample, dry to start, filtered linearly.
void Renderer::Impl::create_wet_map() {
  const Heightfield& t = *terrain;
  wet.assign(static_cast<size_t>(t.nx()) * t.ny(), 0);
  glCreateTextures(GL_TEXTURE_2D, 1, &wet_tex);
  glTextureStorage2D(wet_tex, 1, GL_R8, t.nx(), t.ny());
  glTextureParameteri(wet_tex, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTextureParameteri(wet_tex, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTextureParameteri(wet_tex, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(wet_tex, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTextureSubImage2D(wet_tex, 0, 0, 0, t.nx(), t.ny(), GL_RED, GL_UNSIGNED_BYTE, wet.data());
}

// The samples under this frame's water surface join the wet map.
void Renderer::Impl::mark_wet() {
  const Heightfield& t = *terrain;
  for (size_t k = 0; k + 9 < water_v.size(); k += 10) {
    if (water_v[k + 6] <= 0.0f) continue;  // no depth over the terrain
    const int i = static_cast<int>(std::lround((water_v[k] - t.x0()) / t.dx()));
    const int j = static_cast<int>(std::lround((water_v[k + 1] - t.y0()) / t.dy()));
    if (i < 0 || j < 0 || i >= t.nx() || j >= t.ny()) continue;
    uint8_t& w = wet[static_cast<size_t>(j) * t.nx() + i];
    if (!w) w = 255, wet_dirty = true;
  }
  if (wet_dirty) {
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTextureSubImage2D(wet_tex, 0, 0, 0, t.nx(), t.ny(), GL_RED, GL_UNSIGNED_BYTE, wet.data());
    wet_dirty = false;
  }
}

// The terrain, and the walls on it.
void Renderer::Impl::draw_terrain() {
  glUseProgram(terrain_prog);
  glUniformMatrix4fv(glGetUniformLocation(terrain_prog, "mvp"), 1, GL_FALSE, mvp.data());
  glUniform2f(glGetUniformLocation(terrain_prog, "zrange"), zlo, zhi);
  glUniform3f(glGetUniformLocation(terrain_prog, "sun"), sun.x, sun.y, sun.z);
  const Heightfield& t = *terrain;
  glUniform4f(glGetUniformLocation(terrain_prog, "wet_grid"), static_cast<float>(1.0 / (t.nx() * t.dx())),
              static_cast<float>(1.0 / (t.ny() * t.dy())), static_cast<float>((0.5 - t.x0() / t.dx()) / t.nx()),
              static_cast<float>((0.5 - t.y0() / t.dy()) / t.ny()));
  glBindTextureUnit(0, wet_tex);
  glUniform1i(glGetUniformLocation(terrain_prog, "wet"), 0);
  glBindTextureUnit(1, shadow_tex);
  glUniform1i(glGetUniformLocation(terrain_prog, "shadow_map"), 1);
  glUniformMatrix4fv(glGetUniformLocation(terrain_prog, "light_mvp"), 1, GL_FALSE, light_mvp.data());
  glUniform1f(glGetUniformLocation(terrain_prog, "shadows"), s.shadows ? 1.0f : 0.0f);
  glBindVertexArray(terrain_vao);
  glDrawElements(GL_TRIANGLES, terrain_count, GL_UNSIGNED_INT, nullptr);
  if (wall_count > 0) {
    glBindVertexArray(wall_vao);
    glDrawElements(GL_TRIANGLES, wall_count, GL_UNSIGNED_INT, nullptr);
  }
}

// Sprites from point_v (position, radius, colour and alpha: 8 floats each); those with an
// alpha below 1 soft and blended (spray), the others opaque.
void Renderer::Impl::draw_points() { draw_sprites(point_v); }

void Renderer::Impl::draw_sprites(const std::vector<float>& v) {
  if (v.empty()) return;
  glNamedBufferData(point_vbo, static_cast<GLsizeiptr>(v.size() * sizeof(float)), v.data(), GL_STREAM_DRAW);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glUseProgram(point_prog);
  glUniformMatrix4fv(glGetUniformLocation(point_prog, "mvp"), 1, GL_FALSE, mvp.data());
  const float f = 1.0f / std::tan(0.5f * s.camera.fov_deg * 3.14159265f / 180.0f);
  glUniform1f(glGetUniformLocation(point_prog, "px_per_m"), 0.5f * s.height * f);
  glBindVertexArray(point_vao);
  glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(v.size() / 8));
  glDisable(GL_BLEND);
}

// The scene's places on the terrain, as rows of dots just above it: roads dark, town
// outlines red, points as a short red stack; built once (set_places).
void Renderer::Impl::build_places(const std::vector<PlaceSettings>& places, const Heightfield& t) {
  place_v.clear();
  const float cell = static_cast<float>(std::min(t.dx(), t.dy()));
  const float r = std::max(0.1f * cell, 0.05f), step = 1.2f * r;
  auto dot_at = [&](float x, float y, float lift, float cr, float cg, float cb) {
    if (!t.contains(x, y)) return;
    place_v.insert(place_v.end(), {x, y, t.height(x, y) + r + lift, r, cr, cg, cb, 1.0f});
  };
  for (const PlaceSettings& p : places) {
    if (p.kind == PlaceKind::point) {
      for (int k = 0; k < 3; ++k)
        dot_at(static_cast<float>(p.points[0][0]), static_cast<float>(p.points[0][1]), 2.0f * r * k, 0.85f, 0.15f, 0.12f);
      continue;
    }
    const bool road = p.kind == PlaceKind::line;
    const float cr = road ? 0.22f : 0.80f, cg = road ? 0.22f : 0.18f, cb = road ? 0.24f : 0.15f;
    for (size_t v = 1; v < p.points.size(); ++v) {
      const float ax = static_cast<float>(p.points[v - 1][0]), ay = static_cast<float>(p.points[v - 1][1]);
      const float bx = static_cast<float>(p.points[v][0]), by = static_cast<float>(p.points[v][1]);
      const int n = std::max(1, static_cast<int>(std::hypot(bx - ax, by - ay) / step));
      for (int k = 0; k < n; ++k) {
        const float f = static_cast<float>(k) / n;
        dot_at(ax + f * (bx - ax), ay + f * (by - ay), 0.0f, cr, cg, cb);
      }
    }
  }
}

// The particles as sprites, coloured by speed and state.
void Renderer::Impl::draw_particles(const Particles& p) {
  point_v.clear();
  for (size_t k = 0; k < p.size(); ++k) {
    const float sp = std::sqrt(p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]);
    float r = 0.2f + 0.8f * std::min(sp / 10.0f, 1.0f), g = 0.85f, b = 0.3f;  // by speed: green to yellow
    if (p.flags[k] & kTouched) r = 0.9f, g = 0.15f, b = 0.1f;                // terrain contact: red
    if (p.flags[k] & kFrozen) r = 0.1f, g = 0.3f, b = 0.95f;                 // frozen: blue
    point_v.insert(point_v.end(), {p.x[k], p.y[k], p.z[k], p.radius[k], r, g, b, 1.0f});
  }
  draw_points();
}

// The water mesh of the carpet quads in `quads` (water_v, water_i), and a foam sprite
// per drop vertex (point_v).
void Renderer::Impl::build_water(const Carpet& carpet) {
  water_v.clear();
  water_i.clear();
  const int nv1 = carpet.vertices_x();
  point_v.clear();
  // A quad is surface when none of its corners is a drop, or when at least two are
  // surface (water or border): its drop corners are then drawn as part of the sheet, so
  // that a thin stream whose vertices are partly classed as drops reads more as one
  // surface than as shards. A drop vertex that no drawn quad covers is spray: one small
  // sprite, from the quad whose lower-left corner it is.
  auto surface = [&](int a, int b) {
    const CarpetClass c = carpet.vertex_class(a, b);
    return c == CarpetClass::water || c == CarpetClass::border;
  };
  drawn.clear();
  for (uint32_t q : quads) {
    const int i = static_cast<int>(q % nv1), j = static_cast<int>(q / nv1);
    const int drops = (carpet.vertex_class(i, j) == CarpetClass::drop) + (carpet.vertex_class(i + 1, j) == CarpetClass::drop) +
                      (carpet.vertex_class(i, j + 1) == CarpetClass::drop) +
                      (carpet.vertex_class(i + 1, j + 1) == CarpetClass::drop);
    const int surf = surface(i, j) + surface(i + 1, j) + surface(i, j + 1) + surface(i + 1, j + 1);
    if (drops == 0 || surf >= 2) drawn.insert(q);
  }
  for (uint32_t q : quads) {
    const int i = static_cast<int>(q % nv1), j = static_cast<int>(q / nv1);
    if (!drawn.count(q)) {
      if (carpet.vertex_class(i, j) == CarpetClass::drop) {
        // Covered by a drawn quad around it: part of the sheet, no sprite.
        bool covered = false;
        for (int b = -1; b <= 0 && !covered; ++b)
          for (int a = -1; a <= 0 && !covered; ++a)
            covered = i + a >= 0 && j + b >= 0 && drawn.count(static_cast<uint32_t>((j + b) * nv1 + (i + a)));
        // Spray is in the air: a drop within a spacing of the ground is a thin film, which
        // would read as a grid of dots on the bed; it is not drawn.
        const bool airborne = carpet.height(i, j) - carpet.terrain_at(i, j) > carpet.spacing();
        if (!covered && airborne)
          point_v.insert(point_v.end(), {carpet.vertex_x(i), carpet.vertex_y(j), carpet.height(i, j),
                                         0.3f * carpet.spacing(), 0.88f, 0.94f, 0.98f, 0.7f});
      }
      continue;
    }
    const uint32_t base = static_cast<uint32_t>(water_v.size() / 10);
    for (int b = 0; b < 2; ++b)
      for (int a = 0; a < 2; ++a) {
        const Vec3 n = carpet.normal(i + a, j + b);
        const float h = carpet.height(i + a, j + b), t = carpet.terrain_at(i + a, j + b);
        const auto u = carpet.velocity(i + a, j + b);
        water_v.insert(water_v.end(), {carpet.vertex_x(i + a), carpet.vertex_y(j + b), h, n.x, n.y, n.z, h - t,
                                       float(int(carpet.vertex_class(i + a, j + b))), u[0], u[1]});
      }
    water_i.insert(water_i.end(), {base, base + 1, base + 3, base, base + 3, base + 2});
  }
}

// The water mesh, blended over what is drawn.
void Renderer::Impl::draw_water(const Carpet& carpet, float time, bool mask) {
  glNamedBufferData(water_vbo, static_cast<GLsizeiptr>(water_v.size() * sizeof(float)), water_v.data(),
                    GL_STREAM_DRAW);
  glNamedBufferData(water_ibo, static_cast<GLsizeiptr>(water_i.size() * sizeof(uint32_t)), water_i.data(),
                    GL_STREAM_DRAW);
  glEnable(GL_BLEND);
  if (mask) {
    glBlendFunc(GL_ZERO, GL_ZERO);  // whatever the fragment's colour: 0
  } else {
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  }
  glUseProgram(water_prog);
  glUniformMatrix4fv(glGetUniformLocation(water_prog, "mvp"), 1, GL_FALSE, mvp.data());
  glUniform3f(glGetUniformLocation(water_prog, "eye"), eye.x, eye.y, eye.z);
  glUniform3f(glGetUniformLocation(water_prog, "sun"), sun.x, sun.y, sun.z);
  glUniform1f(glGetUniformLocation(water_prog, "depth_scale"), 2.0f * carpet.spacing());
  glUniform1f(glGetUniformLocation(water_prog, "lift"), 0.05f * carpet.spacing());
  glUniform1f(glGetUniformLocation(water_prog, "streak_scale"), s.streaks ? carpet.spacing() : 0.0f);
  glUniform1f(glGetUniformLocation(water_prog, "time"), time);
  glUniform1f(glGetUniformLocation(water_prog, "wave_amp"), s.waves ? 0.15f : 0.0f);
  glUniform1f(glGetUniformLocation(water_prog, "foam"), s.foam ? 1.0f : 0.0f);
  glBindVertexArray(water_vao);
  glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(water_i.size()), GL_UNSIGNED_INT, nullptr);
  glDisable(GL_BLEND);
}

// The frame as RGB, top row first.
void Renderer::Impl::read_pixels(std::vector<uint8_t>& rgb) const {
  const int w = s.width, h = s.height;
  std::vector<uint8_t> rgba(static_cast<size_t>(w) * h * 4);
  if (resolve_fbo) {
    glBlitNamedFramebuffer(fbo, resolve_fbo, 0, 0, w, h, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, resolve_fbo);
  }
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
  if (resolve_fbo) glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
  rgb.resize(static_cast<size_t>(w) * h * 3);
  for (int y = 0; y < h; ++y)  // GL's rows run bottom-up
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        rgb[(static_cast<size_t>(y) * w + x) * 3 + c] = rgba[(static_cast<size_t>(h - 1 - y) * w + x) * 4 + c];
}

void Renderer::draw(const Carpet* carpet, const Particles& p, std::vector<uint8_t>& rgb, float time,
                    std::vector<uint8_t>* mask) {
  Impl& d = *d_;
  d.begin_frame();
  if (d.s.terrain) d.draw_terrain();
  if (d.s.terrain) d.draw_sprites(d.place_v);
  if (d.s.particles && p.size() > 0) d.draw_particles(p);
  d.quads.clear();
  if (d.s.carpet && carpet) {
    const CarpetView view = frustum();  // only what the camera sees
    carpet->traverse(d.quads, &view);
    d.build_water(*carpet);
    if (d.s.wet_map) d.mark_wet();  // drawn from the next frame on
    if (!d.water_i.empty()) d.draw_water(*carpet, time);
    d.sprites = d.point_v.size() / 8;
    d.draw_points();  // the drops
  } else {
    d.sprites = 0;
  }
  d.read_pixels(rgb);
  if (!mask) return;
  // The mask: the terrain (and walls) into depth only, then every water fragment
  // black on white (blending with zero factors writes 0 whatever the fragment's colour).
  const float white[4] = {1, 1, 1, 1}, one = 1.0f;
  glClearNamedFramebufferfv(d.fbo, GL_COLOR, 0, white);
  glClearNamedFramebufferfv(d.fbo, GL_DEPTH, 0, &one);
  glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
  if (d.s.terrain) d.draw_terrain();
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  if (d.s.carpet && carpet && !d.water_i.empty()) d.draw_water(*carpet, time, true);
  std::vector<uint8_t> m;
  d.read_pixels(m);
  mask->assign(m.size() / 3, 0);
  for (size_t k = 0; k < mask->size(); ++k) (*mask)[k] = m[3 * k] < 128 ? 255 : 0;
}

size_t Renderer::last_sprites() const { return d_->sprites; }

MaskStats mask_stats(const std::vector<uint8_t>& mask, int w, int h) {
  MaskStats st;
  std::vector<uint8_t> seen(mask.size(), 0);
  std::vector<size_t> stack;
  uint64_t largest = 0;
  for (size_t start = 0; start < mask.size() && start < static_cast<size_t>(w) * h; ++start) {
    if (!mask[start] || seen[start]) continue;
    ++st.regions;
    uint64_t size = 0;
    stack.assign(1, start);
    seen[start] = 1;
    while (!stack.empty()) {
      const size_t k = stack.back();
      stack.pop_back();
      ++size;
      const int x = static_cast<int>(k % w), y = static_cast<int>(k / w);
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int nx = x + dx, ny = y + dy;
          if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
          const size_t n = static_cast<size_t>(ny) * w + nx;
          if (mask[n] && !seen[n]) seen[n] = 1, stack.push_back(n);
        }
    }
    st.water_pixels += size;
    largest = std::max(largest, size);
  }
  st.largest_share = st.water_pixels ? double(largest) / double(st.water_pixels) : 0.0;
  return st;
}

CameraSettings camera_settings(const OutputSettings& o) {
  CameraSettings c;
  c.set = o.camera_set;
  c.position = o.camera_position;
  c.target = o.camera_target;
  c.fov_deg = o.camera_fov;
  return c;
}

RenderSettings render_settings(const OutputSettings& o) {
  RenderSettings rs;
  rs.width = o.width;
  rs.height = o.height;
  rs.particles = o.render_particles;
  rs.waves = o.render_waves;
  rs.samples = o.samples;
  rs.camera = camera_settings(o);
  return rs;
}

std::string find_program(const std::string& name) {
  const char* path = std::getenv("PATH");
  // POSIX: an unset PATH searches an implementation-defined list; this is glibc's.
  const std::string dirs = path ? path : "/bin:/usr/bin";
  size_t from = 0;
  for (;;) {
    const size_t colon = dirs.find(':', from);
    const std::string dir = dirs.substr(from, colon == std::string::npos ? std::string::npos : colon - from);
    // An empty entry is the working directory.
    const std::string candidate = (std::filesystem::path(dir.empty() ? "." : dir) / name).string();
    struct stat st {};
    if (::stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(candidate.c_str(), X_OK) == 0)
      return candidate;
    if (colon == std::string::npos) return "";
    from = colon + 1;
  }
}

std::string require_ffmpeg() {
  const std::string ffmpeg = find_program("ffmpeg");
  if (ffmpeg.empty())
    throw UserError("render", "the video needs ffmpeg, which is not on PATH (Debian: apt-get install ffmpeg); "
                              "or run with --no-render or output.render = false");
  return ffmpeg;
}

namespace {

// Runs argv[0] with argv (no shell: nothing in an argument is interpreted), its
// stdout and stderr written to `log`, and waits for it. While it runs, a set `stop`
// ends it (SIGTERM). Returns its exit status, or -1 when it could not start, died of
// a signal or was stopped.
int run_program(const std::vector<std::string>& argv, const std::string& log, const std::atomic<int>* stop) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int err = posix_spawn(&pid, argv[0].c_str(), &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (err != 0) return -1;
  // Polled rather than blocking, so that an interrupt is seen within 50 ms.
  int status = 0;
  bool stopped = false;
  for (;;) {
    const pid_t w = ::waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) return -1;
    if (!stopped && stop && stop->load() != 0) {
      ::kill(pid, SIGTERM);
      stopped = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (stopped || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

}  // namespace

bool encode_video(const std::string& ffmpeg, const std::string& frames_dir, int fps, const std::string& mp4,
                  const std::atomic<int>* stop) {
  namespace fs = std::filesystem;
  // Absolute paths: ffmpeg takes an argument starting with '-' for an option and one
  // with "name:" before any '/' for a protocol. Its image sequence pattern reads '%'
  // as a conversion, so a literal one in the directory is doubled.
  std::string pattern;
  for (char c : fs::absolute(frames_dir).string()) {
    if (c == '%') pattern += '%';
    pattern += c;
  }
  pattern += "/%06d.png";  // the frames are numbered from 000000
  const std::string out = fs::absolute(mp4).string();
  const std::string tmp = out + ".tmp" + std::to_string(::getpid()) + ".mp4";
  const std::string log = (fs::absolute(mp4).parent_path() / "ffmpeg.log").string();
  // Even sizes for yuv420p.
  const int rc = run_program({ffmpeg, "-nostdin", "-hide_banner", "-loglevel", "error", "-y", "-framerate",
                              std::to_string(fps), "-i", pattern, "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v",
                              "libx264", "-pix_fmt", "yuv420p", "-f", "mp4", tmp},
                             log, stop);
  std::error_code ec;
  if (stop && stop->load() != 0) {
    fs::remove(tmp, ec);
    return false;
  }
  if (rc != 0) {
    fs::remove(tmp, ec);
    throw ExternalError(mp4 + ": ffmpeg " + (rc < 0 ? std::string("did not run to its end")
                                                         : "exited with status " + std::to_string(rc)) +
                        " encoding the frames in " + frames_dir + " (its messages: " + log + ")");
  }
  fs::rename(tmp, out, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw ExternalError(mp4 + ": cannot rename the finished video into place: " + ec.message());
  }
  // A clean encode leaves an empty log: nothing to keep.
  if (fs::is_regular_file(log, ec) && fs::file_size(log, ec) == 0) fs::remove(log, ec);
  return true;
}

}  // namespace rivulet
