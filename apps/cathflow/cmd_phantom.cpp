// apps/cathflow/cmd_phantom.cpp — `cathflow phantom`: writes the synthetic beating-heart cine MRI
// as real DICOM MR files (DIR/dicom/) plus its analytic ground truth (DIR/truth.json).
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "cathflow/cli.hpp"
#include "core/phantom/phantom_model.hpp"
#include "nodes/io/phantom_dicom.hpp"

namespace cathflow::cli {
namespace {

struct PhantomCliOptions {
  std::string out;
  std::string contrast = "enhanced";
  int phases = 20, slices = 12, matrix = 256;
  std::string spacing = "1.5,1.5,8";
  bool oblique = false;
  double snr = 20;
  std::uint64_t seed = 1;
  double heart_rate = 70;
  bool quiet = false;
  // Realism: the preset, then per-feature overrides (empty / negative: the preset's value).
  std::string realism = "simple";
  std::string outflow_tract, left_atrium, rv_wrap, papillary, extra_structure, thorax,
      partial_volume;
  double coil_shading = -1, flow_voids = -1, slice_shift_mm = -1, hrv = -1;
};

bool parse_spacing(const std::string& s, Vec3& out, std::string& why) {
  std::stringstream ss(s);
  std::string part;
  double v[3];
  int n = 0;
  while (std::getline(ss, part, ',')) {
    if (n == 3) {
      why = "more than three values";
      return false;
    }
    try {
      std::size_t used = 0;
      v[n] = std::stod(part, &used);
      if (used != part.size()) throw std::invalid_argument(part);
    } catch (...) {
      why = "'" + part + "' is not a number";
      return false;
    }
    ++n;
  }
  if (n == 1)
    v[1] = v[2] = v[0];  // --spacing 1 = 1 mm isotropic
  else if (n != 3) {
    why = "expected X,Y,Z (or one value for isotropic voxels)";
    return false;
  }
  out = {v[0], v[1], v[2]};
  return true;
}

int run_phantom(const PhantomCliOptions& c) {
  phantom::PhantomOptions o;
  o.contrast = c.contrast;
  o.phases = c.phases;
  o.slices = c.slices;
  o.matrix = c.matrix;
  o.oblique = c.oblique;
  o.snr = c.snr;
  o.seed = c.seed;
  o.heart_rate_bpm = c.heart_rate;
  o.apply_preset(c.realism);
  auto flag = [](const std::string& v, bool& f) {
    if (!v.empty()) f = v == "on";
  };
  flag(c.outflow_tract, o.outflow_tract);
  flag(c.left_atrium, o.left_atrium);
  flag(c.rv_wrap, o.rv_wrap);
  flag(c.papillary, o.papillary);
  flag(c.extra_structure, o.extra_structure);
  flag(c.thorax, o.thorax);
  flag(c.partial_volume, o.partial_volume);
  for (auto [v, f] :
       {std::pair{c.coil_shading, &o.coil_shading}, std::pair{c.flow_voids, &o.flow_voids},
        std::pair{c.slice_shift_mm, &o.slice_shift_mm}, std::pair{c.hrv, &o.hrv}})
    if (v >= 0) *f = v;
  std::string why;
  if (!parse_spacing(c.spacing, o.spacing, why)) {
    std::cerr << "cathflow phantom: --spacing '" << c.spacing << "': " << why << "\n";
    return 2;
  }
  std::unique_ptr<phantom::HeartModel> model;
  try {
    model = std::make_unique<phantom::HeartModel>(o);
  } catch (const std::exception& e) {
    std::cerr << "cathflow phantom: " << e.what() << "\n";
    return 2;
  }
  try {
    const bool tty = !c.quiet && isatty(fileno(stderr));
    auto progress = [&](double f) {
      if (tty) std::fprintf(stderr, "\rwriting phases: %3.0f %%", 100 * f);
    };
    const io::PhantomWriteResult r = io::write_phantom(*model, c.out, progress);
    if (tty) std::fprintf(stderr, "\n");
    double edv = 0, esv = 1e30;
    int es = 0;
    for (int p = 0; p < model->phase_count(); ++p) {
      edv = std::max(edv, model->lv_volume_ml(p));
      if (model->lv_volume_ml(p) < esv) {
        esv = model->lv_volume_ml(p);
        es = p;
      }
    }
    if (!c.quiet) {
      const auto g = model->geometry();
      std::printf(
          "wrote %d DICOM files to %s (%d phases x %d slices, %dx%d, %.4g x %.4g x %.4g mm, "
          "%s%s)\n",
          r.files, r.dicom_dir.string().c_str(), model->phase_count(), g.size[2], g.size[0],
          g.size[1], g.spacing[0], g.spacing[1], g.spacing[2], o.contrast.c_str(),
          o.oblique ? ", oblique" : "");
      std::printf("wrote %s: LV EDV %.2f ml, ESV %.2f ml (phase %d, %.0f ms), EF %.1f %%\n",
                  r.truth_file.string().c_str(), edv, esv, es, model->trigger_time_ms(es),
                  100 * (edv - esv) / edv);
      if (!o.is_simple())
        std::printf("realism %s: truth.json holds the cavity masks, slice shifts, trigger times\n",
                    o.realism.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "cathflow phantom: " << e.what() << "\n";
    return 2;
  }
}

Action setup_phantom(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "phantom",
      "Write the synthetic beating-heart cine MRI: DIR/dicom/ (DICOM MR) + DIR/truth.json");
  auto o = std::make_shared<PhantomCliOptions>();
  cmd->add_option("--out", o->out, "output folder (DIR/dicom/ and DIR/truth.json are written)")
      ->required();
  cmd->add_option("--contrast", o->contrast, "enhanced (bright blood) or unenhanced (SSFP-like)")
      ->check(CLI::IsMember({"enhanced", "unenhanced"}));
  cmd->add_option("--phases", o->phases, "cardiac phases in the heartbeat (1..200)");
  cmd->add_option("--slices", o->slices, "short-axis slices (1..1024)");
  cmd->add_option("--spacing", o->spacing,
                  "voxel spacing X,Y,Z in mm (column, row, slice); one value = isotropic");
  cmd->add_option("--matrix", o->matrix, "rows = columns (16..1024)");
  cmd->add_flag("--oblique", o->oblique, "oblique short-axis planes");
  cmd->add_option("--snr", o->snr, "blood-pool signal-to-noise ratio (Rician noise)");
  cmd->add_option("--seed", o->seed, "random seed");
  cmd->add_option("--heart-rate", o->heart_rate, "heart rate in bpm (20..250)");
  cmd->add_flag("--quiet", o->quiet, "print nothing on success");
  cmd->add_option("--realism", o->realism,
                  "simple (the plain phantom) or patient (the anatomy and artefacts of real "
                  "short-axis cine MRI; each can be set with the options below)")
      ->check(CLI::IsMember({"simple", "patient"}));
  const auto on_off = CLI::IsMember({"on", "off"});
  cmd->add_option("--outflow-tract", o->outflow_tract, "on|off: LV outflow tract + aortic root")
      ->check(on_off);
  cmd->add_option("--left-atrium", o->left_atrium, "on|off: LA beyond the mitral valve plane")
      ->check(on_off);
  cmd->add_option("--rv-wrap", o->rv_wrap, "on|off: RV wrapping the septum, thin basal septum")
      ->check(on_off);
  cmd->add_option("--papillary", o->papillary, "on|off: papillary muscles and trabeculae")
      ->check(on_off);
  cmd->add_option("--extra-structure", o->extra_structure, "on|off: bright stomach near the apex")
      ->check(on_off);
  cmd->add_option("--thorax", o->thorax, "on|off: lungs and subcutaneous fat")->check(on_off);
  cmd->add_option("--partial-volume", o->partial_volume,
                  "on|off: partial volume across the slab (on in both presets)")
      ->check(on_off);
  cmd->add_option("--coil-shading", o->coil_shading,
                  "coil shading amplitude 0..0.9 (patient 0.3 = +-30 %)");
  cmd->add_option("--flow-voids", o->flow_voids,
                  "systolic LVOT flow-void depth 0..1 (patient 0.7)");
  cmd->add_option("--slice-shift", o->slice_shift_mm,
                  "per-slice in-plane shift, each component uniform in +-MM (patient 4)");
  cmd->add_option("--hrv", o->hrv,
                  "heart-rate variability between breath-holds: relative SD of RR (patient 0.04)");
  return {cmd, [o] { return run_phantom(*o); }};
}
CATHFLOW_CLI_COMMAND(setup_phantom);

}  // namespace
}  // namespace cathflow::cli
