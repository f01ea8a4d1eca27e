// rivulet validation: the fluid models against analytic solutions and experiments
// (docs/validation.md). Each case builds its own scene, runs it and compares.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "rivulet/model.h"

namespace rivulet {

/// Particle spacings of a case: coarse (the tests), medium, fine.
enum class Resolution { coarse, medium, fine };
/// "coarse", "medium", "fine".
const char* resolution_name(Resolution r);
/// Parses a resolution name; false when unknown.
bool parse_resolution(const std::string& name, Resolution& r);

/// One figure a case checks: the model's value against the reference and the
/// tolerance it must meet (|value - reference| <= tolerance, or value <= tolerance
/// where the reference is a bound: `bound`).
struct ValidationCheck {
  std::string name;   ///< e.g. "pressure_error_max"
  std::string unit;   ///< e.g. "fraction", "m"
  double value = 0;
  double reference = 0;
  double tolerance = 0;
  bool bound = false;  ///< value <= tolerance (reference unused)
  bool pass() const;
};

/// What one case gives.
struct ValidationResult {
  std::string name;         ///< the case
  std::string description;
  std::string model;        ///< the fluid model
  std::string resolution;
  double spacing = 0;       ///< particle spacing (m)
  size_t particles = 0;
  uint64_t steps = 0;
  double simulated_s = 0;
  double wall_s = 0;
  std::vector<ValidationCheck> checks;
  /// The solver's figures of the run (summary.json's "solver"), when the case has one run.
  std::vector<std::pair<std::string, double>> solver;
  std::vector<std::string> files;  ///< written (relative to the output directory)
  bool pass() const;
};

/// How cases run.
struct ValidateOptions {
  Resolution resolution = Resolution::coarse;
  SphModel model = SphModel::wcsph;
  std::string out_dir;      ///< where the CSV and PNG files go ("" : none)
  bool progress = false;    ///< a progress line on stderr
  std::vector<std::string> sets;  ///< scene overrides (key=value) applied to every case's scene
};

/// The cases, in the order `rivulet validate` runs them.
std::vector<std::string> validation_cases();
/// One line on what a case checks.
std::string validation_case_description(const std::string& name);
/// Throws UserError naming the cases when `name` is not one.
void check_validation_case(const std::string& name);
/// Runs one case. Throws UserError for an unknown name.
ValidationResult run_validation(const std::string& name, const ValidateOptions& o);
/// Writes DIR/validation.json and DIR/validation.md (a table of every check).
void write_validation_report(const std::vector<ValidationResult>& results, const std::string& dir);

}  // namespace rivulet
