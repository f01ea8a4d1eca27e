// rivulet splat carpet: the paper's second carpet construction (Section 4.1), which
// splats the particles onto a falling height image of the whole domain. In OpenGL
// 4.5 through EGL (headless: Mesa's llvmpipe without a GPU), and on the CPU as its
// reference.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "rivulet/carpet.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

namespace rivulet {

/// The splat's shape: an ellipse of semi-axes a along the particle's horizontal motion
/// and r across, a = r (1 + min(stretch * |v_h|, 1)), with the height of an
/// ellipsoid cap over it: z + r sqrt(1 - (s/a)^2 - (q/r)^2).
struct SplatShape {
  float stretch = 0.1f;  ///< elongation per m/s of horizontal speed (s/m), capped at 2x
};

/// The splat carpet on the CPU: one height per carpet vertex over the whole domain.
/// Each update: every vertex falls under gravity until `below` under its terrain
/// (pass 1), then each particle's splat raises the vertices under it to its shape's
/// height where that is higher, stopping their fall (pass 2, a max as the depth
/// test keeps the topmost).
class SplatCarpet {
 public:
  SplatCarpet(const Heightfield& terrain, const CarpetSettings& s, SplatShape shape = {});
  void update(const Particles& p, float dt);
  int size() const { return n_; }  ///< vertices per side
  float spacing() const { return s_.spacing; }
  const std::vector<float>& heights() const { return h_; }    ///< row-major, size() x size()
  const std::vector<float>& terrain() const { return t_; }   ///< terrain at the vertices

 private:
  CarpetSettings s_;
  SplatShape shape_;
  int n_ = 0;
  float x0_ = 0, y0_ = 0;
  std::vector<float> h_, v_, t_;
};

/// The same algorithm in OpenGL 4.5 (core) through EGL with no window: two height
/// images in ping-pong; pass 1 draws the fallen carpet and writes its height as
/// depth, pass 2 splats the particles as point sprites whose fragments carry the
/// splat shape's height as depth, with the depth test keeping the topmost; pass 3
/// draws the carpet as triangle strips (into an offscreen image).
class GlCarpet {
 public:
  /// Throws UserError, saying why and what to install, when no EGL display or no
  /// OpenGL 4.5 context can be had.
  GlCarpet(const Heightfield& terrain, const CarpetSettings& s, SplatShape shape = {});
  ~GlCarpet();
  GlCarpet(const GlCarpet&) = delete;
  GlCarpet& operator=(const GlCarpet&) = delete;
  void update(const Particles& p, float dt);
  /// Reads the current heights back (row-major, size() x size()).
  void read_heights(std::vector<float>& out) const;
  /// Draws the carpet as triangle strips seen from above into an offscreen image and
  /// returns how many of its pixels are water (carpet above the terrain).
  size_t draw_top_view(int width, int height);
  int size() const;
  std::string renderer() const;  ///< GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"

 private:
  struct Impl;
  std::unique_ptr<Impl> d_;
};

/// True when GlCarpet can be created here (an EGL display with OpenGL 4.5 core).
bool gl_carpet_available(std::string* why = nullptr);

}  // namespace rivulet
