// Loads a built-in scene, changes it, steps it, reads its particles and writes a file:
//   river_example [SCENE] [STEPS] [OUT.vtp]
#include <rivulet/rivulet.h>

#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
  const std::string scene = argc > 1 ? argv[1] : "cascade";
  const long steps = argc > 2 ? std::atol(argv[2]) : 200;
  const std::string out = argc > 3 ? argv[3] : "particles.vtp";
  try {
    rivulet::Simulation sim = rivulet::Simulation::load(scene);
    sim.set("sph.viscosity", "0.3");  // a scene key, before the first step
    sim.step(steps / 2);
    sim.set_wind(2.0, 0.0, 0.0, 0.1);  // wind and springs change between steps
    sim.step(steps - steps / 2);
    const rivulet::Particles& p = sim.particles();
    double z = 0, speed2 = 0;
    for (size_t k = 0; k < p.size(); ++k) z += p.z[k], speed2 += p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k];
    std::printf("%s (rivulet %s, commit %s): %ld steps, t = %.2f s, %zu particles, mean height %.2f m, "
                "mean squared speed %.3f m^2/s^2\n",
                scene.c_str(), rivulet::version(), rivulet::build_commit(), static_cast<long>(sim.steps()), sim.time(),
                p.size(), p.size() ? z / p.size() : 0.0, p.size() ? speed2 / p.size() : 0.0);
    sim.write_particles(out);
    std::printf("wrote %s\n", out.c_str());
  } catch (const rivulet::UserError& e) {
    std::fprintf(stderr, "river_example: %s\n", e.what());
    return 2;
  }
  return 0;
}
