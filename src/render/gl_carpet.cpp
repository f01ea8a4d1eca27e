// The splat carpet in OpenGL 4.5 core through EGL, headless.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "rivulet/splat_carpet.h"

#include "render/gl_context.h"

namespace rivulet {

using gl::Context;
using gl::program;
using gl::kInstall;

namespace {

// Heights map to depth linearly over [lo, hi], so that the depth test keeps the
// topmost surface (GL_GREATER).
const char* kDepth = R"(
uniform float z_lo, z_inv;
float depth_of(float h) { return clamp((h - z_lo) * z_inv, 0.0, 1.0); }
)";

const char* kFullscreenVs = R"(#version 450 core
void main() {
  vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
  gl_Position = vec4(p, 0.0, 1.0);
}
)";

// Pass 1: every vertex falls under gravity until `below` under its terrain.
std::string fall_fs() {
  return std::string(R"(#version 450 core
layout(binding = 0) uniform sampler2D state;    // (height, fall speed)
layout(binding = 1) uniform sampler2D terrain;
uniform float g, dt, below;
layout(location = 0) out vec2 result;
)") + kDepth + R"(
void main() {
  ivec2 c = ivec2(gl_FragCoord.xy);
  vec2 s = texelFetch(state, c, 0).xy;
  float t = texelFetch(terrain, c, 0).x;
  float vn = s.y + g * dt;
  float hn = s.x - vn * dt;
  float fl = t - below;
  if (hn < fl) { hn = fl; vn = 0.0; }
  result = vec2(hn, vn);
  gl_FragDepth = depth_of(hn);
}
)";
}

// Pass 2: each particle is a point sprite covering its splat; a fragment inside the
// ellipse carries the ellipsoid cap's height as its depth.
const char* kSplatVs = R"(#version 450 core
layout(location = 0) in vec4 pos_r;   // x, y relative to the carpet's corner; z; radius
layout(location = 1) in vec2 vel;     // horizontal velocity
uniform float spacing, stretch;
uniform int n;
flat out vec4 v_pos_r;
flat out vec3 v_frame;  // ex, ey, a
void main() {
  float speed = length(vel);
  float a = pos_r.w * (1.0 + min(stretch * speed, 1.0));
  v_frame = vec3(speed > 1e-6 ? vel / speed : vec2(1.0, 0.0), a);
  v_pos_r = pos_r;
  vec2 pix = pos_r.xy / spacing + 0.5;  // pixel i covers vertex i
  gl_Position = vec4(pix / float(n) * 2.0 - 1.0, 0.0, 1.0);
  gl_PointSize = 2.0 * ceil(a / spacing) + 3.0;
}
)";

std::string splat_fs() {
  return std::string(R"(#version 450 core
uniform float spacing;
flat in vec4 v_pos_r;
flat in vec3 v_frame;
layout(location = 0) out vec2 result;
)") + kDepth + R"(
void main() {
  vec2 ij = floor(gl_FragCoord.xy);
  float wx = ij.x * spacing - v_pos_r.x, wy = ij.y * spacing - v_pos_r.y;
  float s = wx * v_frame.x + wy * v_frame.y, q = wy * v_frame.x - wx * v_frame.y;
  float a = v_frame.z, r = v_pos_r.w;
  float f = 1.0 - (s / a) * (s / a) - (q / r) * (q / r);
  if (f < 0.0) discard;
  float top = v_pos_r.z + r * sqrt(f);
  result = vec2(top, 0.0);
  gl_FragDepth = depth_of(top);
}
)";
}

// Pass 3: the carpet as triangle strips, seen from above; water where the carpet is
// above the terrain.
const char* kDrawVs = R"(#version 450 core
layout(binding = 0) uniform sampler2D state;
layout(binding = 1) uniform sampler2D terrain;
uniform int n;
out float above;
void main() {
  int strip = gl_VertexID / (2 * n), k = gl_VertexID % (2 * n);
  ivec2 c = ivec2(k / 2, strip + (k % 2));
  above = texelFetch(state, c, 0).x - texelFetch(terrain, c, 0).x;
  gl_Position = vec4((vec2(c) / float(n - 1)) * 2.0 - 1.0, 0.0, 1.0);
}
)";

const char* kDrawFs = R"(#version 450 core
in float above;
layout(location = 0) out vec4 colour;
void main() {
  if (above <= 0.0) discard;
  colour = vec4(0.15, 0.35, 0.7, 1.0);
}
)";

}  // namespace

struct GlCarpet::Impl {
  Context ctx;
  CarpetSettings s;
  SplatShape shape;
  int n = 0;
  float x0 = 0, y0 = 0, z_lo = 0, z_inv = 1;
  GLuint state[2] = {0, 0}, terrain = 0, depth = 0, fbo[2] = {0, 0};
  GLuint fall = 0, splat = 0, draw = 0, vao = 0, vbo = 0;
  int cur = 0;  // state[cur] holds the current carpet
  std::vector<float> staging;
  std::string renderer;
};

bool gl_carpet_available(std::string* why) {
  Context c;
  const bool ok = c.open();
  if (!ok && why) *why = c.error;
  c.close();
  return ok;
}

GlCarpet::GlCarpet(const Heightfield& t, const CarpetSettings& s, SplatShape shape) : d_(new Impl) {
  Impl& d = *d_;
  if (!d.ctx.open()) throw UserError("OpenGL", d.ctx.error + ": " + kInstall);
  d.s = s;
  d.shape = shape;
  d.renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  // The same vertex grid as SplatCarpet.
  SplatCarpet grid(t, s, shape);
  d.n = grid.size();
  d.x0 = static_cast<float>(t.x0());
  d.y0 = static_cast<float>(t.y0());
  d.z_lo = t.min_height() - s.below - 10.0f;
  d.z_inv = 1.0f / (t.max_height() + 1000.0f - d.z_lo);
  const int n = d.n;
  std::vector<float> init(static_cast<size_t>(n) * n * 2);
  for (size_t v = 0; v < grid.heights().size(); ++v) init[2 * v] = grid.heights()[v];
  glCreateTextures(GL_TEXTURE_2D, 2, d.state);
  for (GLuint tex : d.state) {
    glTextureStorage2D(tex, 1, GL_RG32F, n, n);
    glTextureSubImage2D(tex, 0, 0, 0, n, n, GL_RG, GL_FLOAT, init.data());
    glTextureParameteri(tex, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTextureParameteri(tex, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  }
  glCreateTextures(GL_TEXTURE_2D, 1, &d.terrain);
  glTextureStorage2D(d.terrain, 1, GL_R32F, n, n);
  glTextureSubImage2D(d.terrain, 0, 0, 0, n, n, GL_RED, GL_FLOAT, grid.terrain().data());
  glCreateTextures(GL_TEXTURE_2D, 1, &d.depth);
  glTextureStorage2D(d.depth, 1, GL_DEPTH_COMPONENT32F, n, n);
  glCreateFramebuffers(2, d.fbo);
  for (int k = 0; k < 2; ++k) {
    glNamedFramebufferTexture(d.fbo[k], GL_COLOR_ATTACHMENT0, d.state[k], 0);
    glNamedFramebufferTexture(d.fbo[k], GL_DEPTH_ATTACHMENT, d.depth, 0);
    if (glCheckNamedFramebufferStatus(d.fbo[k], GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw UserError("OpenGL", "the carpet's framebuffer is not complete on " + d.renderer);
  }
  d.fall = program(kFullscreenVs, fall_fs().c_str());
  d.splat = program(kSplatVs, splat_fs().c_str());
  d.draw = program(kDrawVs, kDrawFs);
  glCreateVertexArrays(1, &d.vao);
  glCreateBuffers(1, &d.vbo);
  glEnable(GL_PROGRAM_POINT_SIZE);
}

GlCarpet::~GlCarpet() {
  Impl& d = *d_;
  if (d.ctx.context != EGL_NO_CONTEXT) {
    glDeleteProgram(d.fall);
    glDeleteProgram(d.splat);
    glDeleteProgram(d.draw);
    glDeleteBuffers(1, &d.vbo);
    glDeleteVertexArrays(1, &d.vao);
    glDeleteFramebuffers(2, d.fbo);
    glDeleteTextures(2, d.state);
    glDeleteTextures(1, &d.terrain);
    glDeleteTextures(1, &d.depth);
  }
  d.ctx.close();
}

int GlCarpet::size() const { return d_->n; }
std::string GlCarpet::renderer() const { return d_->renderer; }

void GlCarpet::update(const Particles& p, float dt) {
  Impl& d = *d_;
  const int src = d.cur, dst = 1 - d.cur;
  glBindFramebuffer(GL_FRAMEBUFFER, d.fbo[dst]);
  glViewport(0, 0, d.n, d.n);
  glBindVertexArray(d.vao);
  // Pass 1: the fall, writing every vertex and its depth.
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_ALWAYS);
  glDepthMask(GL_TRUE);
  glUseProgram(d.fall);
  glBindTextureUnit(0, d.state[src]);
  glBindTextureUnit(1, d.terrain);
  glUniform1f(glGetUniformLocation(d.fall, "g"), d.s.gravity);
  glUniform1f(glGetUniformLocation(d.fall, "dt"), dt);
  glUniform1f(glGetUniformLocation(d.fall, "below"), d.s.below);
  glUniform1f(glGetUniformLocation(d.fall, "z_lo"), d.z_lo);
  glUniform1f(glGetUniformLocation(d.fall, "z_inv"), d.z_inv);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  // Pass 2: the splats, kept where they are higher.
  d.staging.clear();
  for (size_t k = 0; k < p.size(); ++k) {
    const float px = p.x[k] - d.x0, py = p.y[k] - d.y0;
    if (!(std::isfinite(px) && std::isfinite(py) && std::isfinite(p.z[k]) && p.radius[k] > 0)) continue;
    d.staging.insert(d.staging.end(), {px, py, p.z[k], p.radius[k], p.vx[k], p.vy[k]});
  }
  const GLsizei count = static_cast<GLsizei>(d.staging.size() / 6);
  if (count > 0) {
    glNamedBufferData(d.vbo, static_cast<GLsizeiptr>(d.staging.size() * sizeof(float)), d.staging.data(),
                      GL_STREAM_DRAW);
    glVertexArrayVertexBuffer(d.vao, 0, d.vbo, 0, 6 * sizeof(float));
    glEnableVertexArrayAttrib(d.vao, 0);
    glEnableVertexArrayAttrib(d.vao, 1);
    glVertexArrayAttribFormat(d.vao, 0, 4, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribFormat(d.vao, 1, 2, GL_FLOAT, GL_FALSE, 4 * sizeof(float));
    glVertexArrayAttribBinding(d.vao, 0, 0);
    glVertexArrayAttribBinding(d.vao, 1, 0);
    glDepthFunc(GL_GREATER);
    glUseProgram(d.splat);
    glUniform1f(glGetUniformLocation(d.splat, "spacing"), d.s.spacing);
    glUniform1f(glGetUniformLocation(d.splat, "stretch"), d.shape.stretch);
    glUniform1i(glGetUniformLocation(d.splat, "n"), d.n);
    glUniform1f(glGetUniformLocation(d.splat, "z_lo"), d.z_lo);
    glUniform1f(glGetUniformLocation(d.splat, "z_inv"), d.z_inv);
    glDrawArrays(GL_POINTS, 0, count);
    glDisableVertexArrayAttrib(d.vao, 0);
    glDisableVertexArrayAttrib(d.vao, 1);
  }
  d.cur = dst;
}

void GlCarpet::read_heights(std::vector<float>& out) const {
  const Impl& d = *d_;
  std::vector<float> rg(static_cast<size_t>(d.n) * d.n * 2);
  glGetTextureImage(d.state[d.cur], 0, GL_RG, GL_FLOAT, static_cast<GLsizei>(rg.size() * sizeof(float)), rg.data());
  out.resize(static_cast<size_t>(d.n) * d.n);
  for (size_t v = 0; v < out.size(); ++v) out[v] = rg[2 * v];
}

size_t GlCarpet::draw_top_view(int width, int height) {
  Impl& d = *d_;
  GLuint colour = 0, fbo = 0;
  glCreateTextures(GL_TEXTURE_2D, 1, &colour);
  glTextureStorage2D(colour, 1, GL_RGBA8, width, height);
  glCreateFramebuffers(1, &fbo);
  glNamedFramebufferTexture(fbo, GL_COLOR_ATTACHMENT0, colour, 0);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glViewport(0, 0, width, height);
  glDisable(GL_DEPTH_TEST);
  const float clear[4] = {0, 0, 0, 0};
  glClearNamedFramebufferfv(fbo, GL_COLOR, 0, clear);
  glUseProgram(d.draw);
  glBindTextureUnit(0, d.state[d.cur]);
  glBindTextureUnit(1, d.terrain);
  glUniform1i(glGetUniformLocation(d.draw, "n"), d.n);
  glBindVertexArray(d.vao);
  for (int strip = 0; strip + 1 < d.n; ++strip) glDrawArrays(GL_TRIANGLE_STRIP, strip * 2 * d.n, 2 * d.n);
  std::vector<unsigned char> px(static_cast<size_t>(width) * height * 4);
  glReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, px.data());
  size_t water = 0;
  for (size_t k = 3; k < px.size(); k += 4) water += px[k] == 255;
  glDeleteFramebuffers(1, &fbo);
  glDeleteTextures(1, &colour);
  return water;
}

}  // namespace rivulet
