// rivulet renderer: headless pictures of the terrain, the carpet and the particles
// through OpenGL 4.5 and EGL (Mesa's llvmpipe without a GPU).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rivulet/carpet.h"
#include "rivulet/core.h"
#include "rivulet/model.h"
#include "rivulet/scenario.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"

namespace rivulet {

/// A camera; without `set`, the view is framed on the terrain automatically.
struct CameraSettings {
  bool set = false;
  Vec3 position{};
  Vec3 target{};
  float fov_deg = 40.0f;  ///< vertical field of view (degrees)
};

struct RenderSettings {
  int width = 960, height = 540;  ///< image size (pixels)
  CameraSettings camera;
  bool terrain = true, carpet = true;
  bool streaks = true;     ///< the carpet's surface velocity shown as streaks along the flow
  bool waves = false;      ///< procedural gravity waves on the water's shading
  /// Draw with the OpenGL 4.5 context current on this thread (a window's) instead of
  /// opening a headless EGL one.
  bool use_current_context = false;
  bool particles = false;  ///< the debug view: frozen blue, terrain contact red, others by speed
  /// Multisample anti-aliasing, samples a pixel (1: none; capped at the driver's). 0:
  /// automatic: 4 on a GPU, none on a software renderer (llvmpipe), where 4 samples
  /// cost half as much again per frame.
  int samples = 0;
  /// The wet map (the paper's future work): ground the drawn water has covered stays
  /// darker in later frames.
  bool wet_map = true;
  /// Foam on supercritical water (Froude number above 1.5), carried with the flow.
  bool foam = true;
  /// Shadows the terrain and walls cast in the sun (a shadow map).
  bool shadows = true;
};

/// A water mask's figures: what a person sees as "one stream" or "shards".
struct MaskStats {
  uint64_t water_pixels = 0;
  int regions = 0;             ///< 8-connected groups of water pixels
  double largest_share = 0;    ///< the largest region's share of the water pixels (0 without water)
};
/// The figures of a mask (one byte per pixel, nonzero: water), w x h.
MaskStats mask_stats(const std::vector<uint8_t>& mask, int w, int h);

/// Draws frames offscreen and returns them as RGB bytes (top row first).
/// - terrain: coloured by elevation, rock grey on steep slopes, hill-shaded by a sun;
/// - carpet: water coloured by its depth over the terrain, with the sky reflected at
///   grazing angles (Fresnel) and the sun's highlight; streaks along its surface
///   velocity; lifted slightly where it nearly meets the terrain so that it does not
///   flicker through it;
/// - particles: sprites coloured as the paper's Figure 4.
class Renderer {
 public:
  /// Throws UserError saying why and what to install when there is no EGL/OpenGL 4.5.
  Renderer(const Heightfield& terrain, const RenderSettings& s);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;
  /// `time` (s) moves the streaks with the flow from frame to frame. With `mask`, a
  /// second pass fills it with one byte per pixel (top row first): 255 where the water
  /// surface is drawn (in front of the terrain), 0 elsewhere; spray is not water.
  void draw(const Carpet* carpet, const Particles& p, std::vector<uint8_t>& rgb, float time = 0.0f,
            std::vector<uint8_t>* mask = nullptr);
  /// Spray sprites (the carpet's drop vertices) drawn in the last frame.
  size_t last_sprites() const;
  /// Moves the camera.
  void set_camera(Vec3 eye, Vec3 target);
  /// Draws at another image size from the next frame on (a resized window); the camera
  /// keeps its eye and target. Throws UserError for a size outside [16, 8192].
  void resize(int width, int height);
  Vec3 eye() const;
  Vec3 target() const;
  /// The settings; toggles (terrain, carpet, streaks, particles, waves) apply to the next frame.
  RenderSettings& settings();
  /// The dams' walls as drawn from now on, at time t (s): a breach gap lowers as it
  /// opens. Boxes of the wall's thickness from under the terrain to the wall's top.
  void set_walls(const std::vector<DamSettings>& dams, double t);
  /// The scene's places drawn on the terrain from now on: roads as dark dotted lines,
  /// towns' outlines red, points as short red markers, just above the ground.
  void set_places(const std::vector<PlaceSettings>& places);
  /// The ray through pixel (px, py): origin and unit direction.
  bool ray(float px, float py, Vec3& origin, Vec3& dir) const;
  /// Projects a world point to pixel coordinates (x right, y down); false when behind.
  bool project(Vec3 w, float& px, float& py) const;
  /// The camera's view frustum as carpet view planes: the carpet is built only where
  /// it can be seen.
  CarpetView frustum() const;
  /// Carpet quads drawn in the last frame.
  size_t last_quads() const;
  int width() const;
  int height() const;
  std::string renderer() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> d_;
};

/// The camera a scene asks for (`[camera]`), or automatic framing.
CameraSettings camera_settings(const OutputSettings& o);
/// What `rivulet run` draws for a scene: its image size, camera, waves and particles.
RenderSettings render_settings(const OutputSettings& o);

/// The path of an executable `name` in the directories of $PATH, as execvp would
/// find it; "" when there is none.
std::string find_program(const std::string& name);

/// The path of ffmpeg (find_program). Throws UserError, saying what to install, when
/// there is none: a run that makes a video calls it before it simulates anything.
std::string require_ffmpeg();

/// Encodes numbered PNG frames (frames_dir/000000.png, ...) into an H.264 MP4 by
/// running `ffmpeg` (a path, from require_ffmpeg) with an argument vector, no shell.
/// The video is written under a temporary name and renamed; ffmpeg's messages go to
/// ffmpeg.log beside it (removed when empty). A nonzero `stop` ends the encoding: the
/// function then returns false and leaves no video. Throws std::runtime_error, naming
/// the log, when ffmpeg fails.
bool encode_video(const std::string& ffmpeg, const std::string& frames_dir, int fps, const std::string& mp4,
                  const std::atomic<int>* stop = nullptr);

}  // namespace rivulet
