// `rivulet view`: a window to play with water on terrain (GLFW + Dear ImGui). The
// renderer draws the scene offscreen in the window's context, and the image is shown
// under the panel.
#include "view.h"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "rivulet/plot.h"
#include "rivulet/render.h"
#include "rivulet/rivulet.h"

namespace {

using namespace rivulet;

// The first point where the ray meets the terrain (a march, then halving); false
// when it leaves the terrain's extent first.
bool hit_terrain(const Heightfield& t, Vec3 o, Vec3 d, Vec3& at) {
  const float step = 0.5f * static_cast<float>(std::min(t.dx(), t.dy()));
  const float far = 4.0f * static_cast<float>(std::max(t.x1() - t.x0(), t.y1() - t.y0()) + (t.max_height() - t.min_height()));
  float a = 0;
  for (float s = step; s < far; s += step) {
    const Vec3 p = o + s * d;
    if (p.z < t.height(p.x, p.y) && t.contains(p.x, p.y)) {
      float lo = a, hi = s;
      for (int k = 0; k < 30; ++k) {
        const float mid = 0.5f * (lo + hi);
        const Vec3 q = o + mid * d;
        (q.z < t.height(q.x, q.y) ? hi : lo) = mid;
      }
      at = o + lo * d;
      return true;
    }
    a = s;
  }
  return false;
}

struct Orbit {
  Vec3 target;
  float distance, azimuth, elevation;  // m, rad, rad
  Vec3 eye() const {
    return target + distance * Vec3{std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                                    std::sin(elevation)};
  }
};

constexpr int W = 1280, H = 720;  // the window's first size (px); it may be resized

// A resizable OpenGL 4.5 core window, its context not yet current.
GLFWwindow* open_window(const std::string& title) {
  if (!glfwInit())
    throw UserError("view", "no window system (DISPLAY unset?); run under X, or headless with xvfb-run");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 4);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 5);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_RESIZABLE, GLFW_TRUE);
  GLFWwindow* win = glfwCreateWindow(W, H, title.c_str(), nullptr, nullptr);
  if (!win) {
    glfwTerminate();
    throw UserError("view", "cannot open an OpenGL 4.5 window");
  }
  return win;
}

// The orbit that starts where the renderer framed the scene.
Orbit orbit_of(const Renderer& renderer) {
  Orbit orbit;
  const Vec3 e = renderer.eye(), t = renderer.target(), d = e - t;
  orbit.target = t;
  orbit.distance = std::sqrt(dot(d, d));
  orbit.azimuth = std::atan2(d.y, d.x);
  orbit.elevation = std::asin(std::clamp(d.z / orbit.distance, -1.0f, 1.0f));
  return orbit;
}

// The script's commands: split at ';', leading blanks dropped, empty ones skipped.
std::vector<std::string> script_commands(const std::string& script) {
  std::vector<std::string> commands;
  std::stringstream ss(script);
  std::string c;
  while (std::getline(ss, c, ';')) {
    c.erase(0, c.find_first_not_of(' '));
    if (!c.empty()) commands.push_back(c);
  }
  return commands;
}

// The window's back buffer (W x H) as a PNG, rows top first.
void save_screenshot(const std::string& path, int W, int H) {
  std::vector<uint8_t> shot(static_cast<size_t>(W) * H * 3), flipped(shot.size());
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  glReadBuffer(GL_BACK);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, W, H, GL_RGB, GL_UNSIGNED_BYTE, shot.data());
  for (int y = 0; y < H; ++y)
    std::copy_n(&shot[static_cast<size_t>(H - 1 - y) * W * 3], W * 3, &flipped[static_cast<size_t>(y) * W * 3]);
  write_png_rgb(path, W, H, flipped.data());
}

// The viewer's session: the scene, what draws it, and what the panel, the mouse and the
// script have set.
struct Viewer {
  Viewer(Model& m_, State& s_, Workspace& w_, Renderer& renderer_, Carpet& carpet_)
      : m(m_), s(s_), w(w_), renderer(renderer_), carpet(carpet_), orbit(orbit_of(renderer_)),
        wind_drag(m_.sph.wind_drag), scene_springs(m_.springs.size()) {}

  Model& m;
  State& s;
  Workspace& w;
  Renderer& renderer;
  Carpet& carpet;
  Orbit orbit;
  bool paused = false, single = false;
  int steps_per_frame = 2;
  float wind_dir = 0, wind_speed = 0, wind_drag = 0;
  std::vector<std::string> commands;
  size_t next_command = 0;
  std::string shot_file;
  int hold = 0;  // frames to run before the next command
  double fps = 0;
  std::array<double, static_cast<size_t>(Stage::count)> stage_ms{};
  bool dragging = false;
  double press_x = 0, press_y = 0, last_x = 0, last_y = 0;
  int added = 0;
  size_t scene_springs = 0;  // the springs the scene had; those after are placed
  bool panel = true;         // H shows and hides it
  bool h_down = false;
  std::string saved;         // the last file the scene was saved to
  GLFWwindow* window = nullptr;
  void save_scene(const std::string& path);

  void advance(int n);
  bool place_spring(double px, double py);
  bool run_script();
  void toggle(const std::string& what);
  void handle_mouse(GLFWwindow* win);
  void simulate();
  void draw_panel();
};

// n steps, the carpet following each.
void Viewer::advance(int n) {
  for (int k = 0; k < n; ++k) {
    step(m, s, w);
    carpet.update(s.p, static_cast<float>(s.last_taken));
  }
}

// A spring where the pixel's ray meets the terrain; false when it misses.
bool Viewer::place_spring(double px, double py) {
  Vec3 o, d, at;
  renderer.ray(static_cast<float>(px), static_cast<float>(py), o, d);
  if (!hit_terrain(m.terrain, o, d, at)) return false;
  const SpringSettings sp = placed_spring(m, at, s.time, "placed " + std::to_string(++added));
  m.springs.push_back(sp);
  m.max_radius = std::max(m.max_radius, sp.r_max);
  s.springs.push_back({0.0, 0, Rng(mix_seed(m.seed, m.springs.size() - 1))});
  return true;
}

// The script: one command whenever the previous one has had its frames. False on quit.
bool Viewer::run_script() {
  if (hold > 0) {
    --hold;
    return true;
  }
  if (next_command >= commands.size()) return true;
  std::stringstream cs(commands[next_command++]);
  std::string verb;
  cs >> verb;
  if (verb == "step") {
    int n = 1;
    cs >> n;
    advance(n);
  } else if (verb == "run") {
    cs >> hold;
    paused = false;
  } else if (verb == "pause") {
    paused = true;
  } else if (verb == "spring") {
    double x = 0, y = 0;
    cs >> x >> y;
    if (!place_spring(x, y)) std::fprintf(stderr, "rivulet view: no terrain under pixel %g, %g\n", x, y);
  } else if (verb == "toggle") {
    std::string what;
    cs >> what;
    toggle(what);
  } else if (verb == "resize") {
    int ww = 0, hh = 0;
    cs >> ww >> hh;
    if (ww < 16 || hh < 16 || ww > 8192 || hh > 8192)
      throw UserError("--script", "resize: expected a width and a height in [16, 8192]");
    glfwSetWindowSize(window, ww, hh);
  } else if (verb == "save") {
    std::string path;
    cs >> path;
    save_scene(path.empty() ? m.name + "_placed.toml" : path);
  } else if (verb == "screenshot") {
    cs >> shot_file;  // taken from this frame's back buffer, before it is shown
  } else if (verb == "quit") {
    return false;
  } else {
    throw UserError("--script", "unknown command '" + verb + "' (step N, run N, pause, spring X Y, toggle NAME, "
                                "resize W H, save FILE, screenshot FILE, quit)");
  }
  return true;
}

// The scene as it runs (its resolved TOML) with the placed springs added as
// [[springs]] tables: `rivulet run FILE` or `rivulet view FILE` starts from it.
void Viewer::save_scene(const std::string& path) {
  write_atomic(path, [&](std::ostream& out) {
    out << m.scene_toml;
    out.precision(9);
    for (size_t k = scene_springs; k < m.springs.size(); ++k) {
      const SpringSettings& sp = m.springs[k];
      std::string name = sp.name;
      for (char& c : name)
        if (c == '"' || c == '\\' || static_cast<unsigned char>(c) < 32) c = '_';
      out << "\n[[springs]]  # placed in the viewer\nname = \"" << name << "\"\nposition = [" << sp.position.x << ", "
          << sp.position.y << ", " << sp.position.z << "]\nspread = " << sp.spread << "\nrate = " << sp.rate
          << "\nradius = [" << sp.r_min << ", " << sp.r_max << "]\nvelocity = [" << sp.velocity.x << ", " << sp.velocity.y
          << ", " << sp.velocity.z << "]\nstart = " << sp.start << "\nmax_particles = " << sp.max_particles << "\n";
    }
  });
  saved = path;
  std::fprintf(stderr, "rivulet view: saved the scene with %zu placed spring(s) to %s\n", m.springs.size() - scene_springs,
               path.c_str());
}

// The script's "toggle NAME": one layer of the image on or off.
void Viewer::toggle(const std::string& what) {
  RenderSettings& r = renderer.settings();
  if (what == "terrain") r.terrain = !r.terrain;
  else if (what == "carpet") r.carpet = !r.carpet;
  else if (what == "streaks") r.streaks = !r.streaks;
  else if (what == "particles") r.particles = !r.particles;
  else if (what == "waves") r.waves = !r.waves;
  else throw UserError("--script", "unknown toggle '" + what + "' (terrain, carpet, streaks, particles, waves)");
}

// Mouse: drag to orbit (left) or pan (right), scroll to zoom, click to place a spring.
void Viewer::handle_mouse(GLFWwindow* win) {
  ImGuiIO& io = ImGui::GetIO();
  double mx, my;
  glfwGetCursorPos(win, &mx, &my);
  const bool left = glfwGetMouseButton(win, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS;
  const bool right = glfwGetMouseButton(win, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS;
  if (!io.WantCaptureMouse) {
    if ((left || right) && !dragging) {
      dragging = true;
      press_x = last_x = mx;
      press_y = last_y = my;
    }
    if (dragging && left) {
      orbit.azimuth -= 0.005f * static_cast<float>(mx - last_x);
      orbit.elevation = std::clamp(orbit.elevation + 0.005f * static_cast<float>(my - last_y), 0.05f, 1.5f);
    }
    if (dragging && right) {
      const Vec3 f = normalize(orbit.target - orbit.eye()), r = normalize(cross(f, {0, 0, 1}));
      const Vec3 fw = normalize(Vec3{f.x, f.y, 0});
      const float k = 0.0015f * orbit.distance;
      orbit.target = orbit.target - k * static_cast<float>(mx - last_x) * r + k * static_cast<float>(my - last_y) * fw;
    }
    if (io.MouseWheel != 0) orbit.distance *= std::pow(0.9f, io.MouseWheel);
  }
  if (dragging && !left && !right) {
    dragging = false;
    if (std::abs(mx - press_x) + std::abs(my - press_y) < 3 && !io.WantCaptureMouse) place_spring(mx, my);
  }
  last_x = mx;
  last_y = my;
  renderer.set_camera(orbit.eye(), orbit.target);
}

// The frame's steps under the panel's wind, unless paused; the stages' times per step.
void Viewer::simulate() {
  m.sph.wind = {wind_speed * std::cos(wind_dir * 0.0174533f), wind_speed * std::sin(wind_dir * 0.0174533f), 0};
  m.sph.wind_drag = wind_drag;
  if (!paused || single) {
    const auto before = s.timing_ms;
    const int n = single ? 1 : steps_per_frame;
    advance(n);
    for (size_t k = 0; k < stage_ms.size(); ++k) stage_ms[k] = (s.timing_ms[k] - before[k]) / n;
    single = false;
  }
}

// The panel: state, rates, controls, the layers' toggles and the stages' times.
void Viewer::draw_panel() {
  if (!panel) return;
  ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_Once);
  ImGui::SetNextWindowSize(ImVec2(330, 0), ImGuiCond_Once);
  // Its title bar's arrow folds it; H hides it.
  if (!ImGui::Begin("rivulet (H hides)")) {
    ImGui::End();
    return;
  }
  ImGui::Text("%s  t = %.2f s  %zu particles", m.name.c_str(), s.time, s.p.size());
  ImGui::Text("%.1f frames/s", fps);
  ImGui::Checkbox("pause", &paused);
  ImGui::SameLine();
  if (ImGui::Button("step")) single = true;
  ImGui::SliderInt("steps per frame", &steps_per_frame, 1, 20);
  ImGui::SliderFloat("wind direction", &wind_dir, 0, 360, "%.0f deg");
  ImGui::SliderFloat("wind speed", &wind_speed, 0, 30, "%.1f m/s");
  ImGui::SliderFloat("wind drag", &wind_drag, 0, 2, "%.2f 1/s");
  RenderSettings& r = renderer.settings();
  ImGui::Checkbox("terrain", &r.terrain);
  ImGui::SameLine();
  ImGui::Checkbox("carpet", &r.carpet);
  ImGui::SameLine();
  ImGui::Checkbox("streaks", &r.streaks);
  ImGui::SameLine();
  ImGui::Checkbox("particles", &r.particles);
  ImGui::SameLine();
  ImGui::Checkbox("waves", &r.waves);
  if (ImGui::Button("save scene")) save_scene(m.name + "_placed.toml");
  if (!saved.empty()) {
    ImGui::SameLine();
    ImGui::Text("saved %s", saved.c_str());
  }
  if (ImGui::CollapsingHeader("stage times")) {
    for (size_t k = 0; k < stage_ms.size(); ++k)
      ImGui::Text("%-12s %7.3f ms", stage_name(static_cast<Stage>(k)), stage_ms[k]);
  }
  ImGui::TextWrapped("drag: orbit (left), pan (right); scroll: zoom; click the terrain: a new spring");
  ImGui::End();
}

// The texture the rendered image goes to, and the framebuffer that blits it.
struct Screen {
  GLuint tex = 0, fbo = 0;
  int w = 0, h = 0;
};

Screen make_screen(int W, int H) {
  Screen sc;
  sc.w = W, sc.h = H;
  glCreateTextures(GL_TEXTURE_2D, 1, &sc.tex);
  glTextureStorage2D(sc.tex, 1, GL_RGB8, W, H);
  glCreateFramebuffers(1, &sc.fbo);
  glNamedFramebufferTexture(sc.fbo, GL_COLOR_ATTACHMENT0, sc.tex, 0);
  return sc;
}

// Draws the scene offscreen, then shows it in the window with the panel over it.
void draw_frame(Viewer& v, const Screen& sc, std::vector<uint8_t>& rgb) {
  const int W = sc.w, H = sc.h;
  if (!v.m.dams.empty()) v.renderer.set_walls(v.m.dams, v.s.time);
  v.renderer.draw(&v.carpet, v.s.p, rgb, static_cast<float>(v.s.time));
  glTextureSubImage2D(sc.tex, 0, 0, 0, W, H, GL_RGB, GL_UNSIGNED_BYTE, rgb.data());
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glViewport(0, 0, W, H);
  glBlitNamedFramebuffer(sc.fbo, 0, 0, H, W, 0, 0, 0, W, H, GL_COLOR_BUFFER_BIT, GL_NEAREST);  // rows top first
  ImGui_ImplOpenGL3_NewFrame();
  ImGui_ImplGlfw_NewFrame();
  ImGui::NewFrame();
  v.draw_panel();
  ImGui::Render();
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
}

// Frames until the window closes or the script quits.
void run_frames(GLFWwindow* win, Viewer& v, Screen& sc) {
  std::vector<uint8_t> rgb;
  double last = glfwGetTime();
  while (!glfwWindowShouldClose(win)) {
    glfwPollEvents();
    // A resized window: the image follows it.
    int fw = 0, fh = 0;
    glfwGetFramebufferSize(win, &fw, &fh);
    if (fw >= 16 && fh >= 16 && (fw != sc.w || fh != sc.h)) {
      glDeleteFramebuffers(1, &sc.fbo);
      glDeleteTextures(1, &sc.tex);
      sc = make_screen(fw, fh);
      v.renderer.resize(fw, fh);
    }
    const bool h = glfwGetKey(win, GLFW_KEY_H) == GLFW_PRESS;
    if (h && !v.h_down && !ImGui::GetIO().WantCaptureKeyboard) v.panel = !v.panel;
    v.h_down = h;
    if (!v.run_script()) break;
    v.handle_mouse(win);
    v.simulate();
    draw_frame(v, sc, rgb);
    if (!v.shot_file.empty()) {
      save_screenshot(v.shot_file, sc.w, sc.h);
      v.shot_file.clear();
    }
    glfwSwapBuffers(win);
    const double now = glfwGetTime();
    v.fps = 0.9 * v.fps + 0.1 / std::max(now - last, 1e-6);
    last = now;
  }
}

}  // namespace

int cmd_view(const std::string& scene, const std::vector<std::string>& sets, const std::string& script) {
  Model m = load_model(scene, sets);
  State s = make_state(m);
  Workspace w;
  GLFWwindow* win = open_window("rivulet: " + m.name);
  RenderSettings rs;
  rs.width = W;
  rs.height = H;
  rs.camera = camera_settings(m.output);
  rs.use_current_context = true;  // the window's context, current from here on
  glfwMakeContextCurrent(win);
  Renderer renderer(m.terrain, rs);
  renderer.set_places(m.places);
  CarpetSettings cs = carpet_settings(m);
  // Springs placed by clicking may come later: at least a 0.1 m spacing by default.
  if (!(m.output.carpet_spacing > 0)) cs.spacing = 2.0f * std::max(m.max_radius, 0.05f);
  Carpet carpet(m.terrain, cs);
  Viewer v(m, s, w, renderer, carpet);
  glfwSwapInterval(0);
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;
  ImGui_ImplGlfw_InitForOpenGL(win, true);
  ImGui_ImplOpenGL3_Init("#version 450");
  Screen sc = make_screen(W, H);
  v.window = win;
  v.commands = script_commands(script);
  run_frames(win, v, sc);
  std::printf("rivulet view: %.1f frames/s at the end, %zu particles, %d springs placed\n", v.fps, s.p.size(), v.added);
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glDeleteFramebuffers(1, &sc.fbo);
  glDeleteTextures(1, &sc.tex);
  glfwDestroyWindow(win);
  glfwTerminate();
  return 0;
}
