// bench/real_lv — accuracy on real patients, against the experts. For every study under
// ../shared/data/dicom/sunnybrook (dicom/ + contours/i-contours/), runs
//   cathflow run graphs/plan.json --set mri.path=STUDY/dicom --out OUT
// with no other setting, then compares report.json's volumes and OUT/segmentation.nii.gz with
// the expert endocardial contours: EDV, ESV and EF (ours at the experts' ED and ES phases, and at
// our own ED/ES), and the Dice of our cavity cross-section against every expert contour (mean,
// worst). Then, on RVSC patient 09, how much of the expert RV contour the LV cavity covers on every
// image that has one (a leak into the RV would show there).
//
// Usage: bench_real_lv [--data DIR] [--out DIR] [--set NODE.PARAM=VALUE]...
//   --data: the shared data folder (default ../shared/data beside the source tree, or
//   $CATHFLOW_SHARED_DATA); --set: passed to every plan run (e.g. to compare a variant).
// Goals (issue "Real patients"): EDV and ESV within 10 % of the expert's, EF within 5 points, mean
// Dice >= 0.85; on RVSC p09 at most 2 % of the RV's area.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/sys/format.hpp"
#include "nodes/io/dicom_series.hpp"
#include "nodes/io/nifti_volume.hpp"
#include "nodes/segmentation/lv_cavity.hpp"
#include "support/expert_contours.hpp"

namespace fs = std::filesystem;
using namespace cathflow;

namespace {

std::string quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

std::string f1(double v) {
  return fixed(v, 1);
}
std::string f3(double v) {
  return fixed(v, 3);
}

struct Row {
  std::string study;
  double edv = 0, esv = 0, ef = 0, eedv = 0, eesv = 0, eef = 0;
  double own_edv = 0, own_esv = 0, own_ef = 0;
  int own_ed = -1, own_es = -1, ed = -1, es = -1;
  double dice_mean = 0, dice_min = 1;
  int contours = 0;
  std::string slices, expert_slices;
  double seconds = 0;
};

std::vector<LabelVolume> labels_of(const fs::path& nii) {
  const std::vector<Volume> v = io::read_nifti(nii);
  std::vector<LabelVolume> out;
  for (const auto& x : v) {
    LabelVolume l;
    l.geom = x.geom;
    l.labels.resize(x.voxels.size());
    for (std::size_t i = 0; i < x.voxels.size(); ++i) l.labels[i] = x.voxels[i] > 0.5f;
    out.push_back(std::move(l));
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  fs::path data;
  if (const char* e = std::getenv("CATHFLOW_SHARED_DATA"); e && *e) data = e;
  if (data.empty()) data = fs::path(CATHFLOW_SOURCE_DIR) / ".." / "shared" / "data";
  fs::path out = fs::temp_directory_path() / "cathflow-bench-real-lv";
  std::string sets;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--data" && a + 1 < argc) {
      data = argv[++a];
    } else if (arg == "--out" && a + 1 < argc) {
      out = argv[++a];
    } else if (arg == "--set" && a + 1 < argc) {
      sets += " --set " + quote(argv[++a]);
    } else {
      std::cerr << "usage: bench_real_lv [--data DIR] [--out DIR] [--set NODE.PARAM=VALUE]...\n";
      return 2;
    }
  }
  const fs::path sb = data / "dicom" / "sunnybrook";
  if (!fs::is_directory(sb)) {
    std::cerr << "bench_real_lv: " << sb << " is absent: nothing to compare against\n";
    return 0;
  }
  const fs::path cli = fs::path(CATHFLOW_BINARY_DIR) / "bin" / "cathflow";
  const fs::path graph = fs::path(CATHFLOW_SOURCE_DIR) / "graphs" / "plan.json";
  std::vector<fs::path> studies;
  for (const auto& e : fs::directory_iterator(sb))
    if (fs::is_directory(e.path() / "dicom") && fs::is_directory(e.path() / "contours"))
      studies.push_back(e.path());
  std::sort(studies.begin(), studies.end());
  std::vector<Row> rows;
  bool all_met = true;
  for (const fs::path& st_dir : studies) {
    Row r;
    r.study = st_dir.filename().string();
    const fs::path o = out / r.study;
    fs::remove_all(o);
    const std::string cmd = quote(cli.string()) + " run " + quote(graph.string()) +
                            " --set mri.path=" + quote((st_dir / "dicom").string()) + sets +
                            " --out " + quote(o.string()) + " > " + quote((o.string() + ".log")) +
                            " 2>&1";
    fs::create_directories(out);
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = std::system(cmd.c_str());
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (rc != 0) {
      std::cerr << r.study << ": plan.json failed (exit " << rc << "); see " << o << ".log\n";
      all_met = false;
      continue;
    }
    nlohmann::json rep;
    std::ifstream(o / "report.json") >> rep;
    const test::ExpertStudy st = test::load_expert_study(st_dir);
    const auto ours = labels_of(o / "segmentation.nii.gz");
    std::tie(r.ed, r.es) = test::expert_ed_es(st);
    r.eedv = test::expert_volume_ml(st, r.ed);
    r.eesv = test::expert_volume_ml(st, r.es);
    r.eef = 100 * (r.eedv - r.eesv) / r.eedv;
    const auto& vols = rep["volumes"];
    r.edv = vols.at(static_cast<std::size_t>(r.ed))["volume_ml"].get<double>();
    r.esv = vols.at(static_cast<std::size_t>(r.es))["volume_ml"].get<double>();
    r.ef = 100 * (r.edv - r.esv) / r.edv;
    r.own_ed = rep["ed_phase"].get<int>();
    r.own_es = rep["es_phase"].get<int>();
    r.own_edv = rep["ejection_fraction"]["edv_ml"].get<double>();
    r.own_esv = rep["ejection_fraction"]["esv_ml"].get<double>();
    r.own_ef = rep["ejection_fraction"]["ef_percent"].get<double>();
    double dsum = 0;
    int kmin = 999, kmax = -1;
    for (const auto& c : st.contours) {
      const double d = test::contour_dice(st, ours, c);
      dsum += d;
      r.dice_min = std::min(r.dice_min, d);
      kmin = std::min(kmin, c.slice);
      kmax = std::max(kmax, c.slice);
    }
    r.contours = static_cast<int>(st.contours.size());
    r.dice_mean = r.contours ? dsum / r.contours : 0;
    r.expert_slices = std::to_string(kmin) + ".." + std::to_string(kmax);
    const auto& sl = rep["segmentation"]["slices"];
    if (sl.is_array() && !sl.empty())
      r.slices =
          std::to_string(sl.front().get<int>()) + ".." + std::to_string(sl.back().get<int>());
    rows.push_back(r);
  }

  std::cout << "bench_real_lv: graphs/plan.json with no settings" << (sets.empty() ? "" : sets)
            << " against the expert contours (volumes by summation of discs: contour areas x "
               "slice step; ours at the experts' ED/ES phases)\n\n";
  std::cout << "| study | EDV ours / expert (ml) | ESV ours / expert (ml) | EF ours / expert (%) | "
               "Dice mean / worst (n) | LV slices ours / expert | own ED, ES (EF) | plan time |\n"
               "|---|---|---|---|---|---|---|---|\n";
  for (const Row& r : rows) {
    const double e1 = 100 * (r.edv - r.eedv) / r.eedv, e2 = 100 * (r.esv - r.eesv) / r.eesv;
    std::cout << "| " << r.study << " | " << f1(r.edv) << " / " << f1(r.eedv) << " ("
              << (e1 >= 0 ? "+" : "") << f1(e1) << " %) | " << f1(r.esv) << " / " << f1(r.eesv)
              << " (" << (e2 >= 0 ? "+" : "") << f1(e2) << " %) | " << f1(r.ef) << " / "
              << f1(r.eef) << " (" << (r.ef - r.eef >= 0 ? "+" : "") << f1(r.ef - r.eef) << ") | "
              << f3(r.dice_mean) << " / " << f3(r.dice_min) << " (" << r.contours << ") | "
              << r.slices << " / " << r.expert_slices << " | " << r.own_ed << ", " << r.own_es
              << " (" << f1(r.own_ef) << " %; expert " << r.ed << ", " << r.es << ") | "
              << f1(r.seconds) << " s |\n";
  }
  std::cout << "\nGoals: EDV, ESV within 10 %, EF within 5 points, mean Dice >= 0.85\n";
  for (const Row& r : rows) {
    const bool edv = std::abs(r.edv - r.eedv) / r.eedv <= 0.10;
    const bool esv = std::abs(r.esv - r.eesv) / r.eesv <= 0.10;
    const bool ef = std::abs(r.ef - r.eef) <= 5;
    const bool dice = r.dice_mean >= 0.85;
    all_met = all_met && edv && esv && ef && dice;
    std::cout << "  " << r.study << ": EDV " << (edv ? "met" : "NOT met") << ", ESV "
              << (esv ? "met" : "NOT met") << ", EF " << (ef ? "met" : "NOT met") << ", Dice "
              << (dice ? "met" : "NOT met") << "\n";
  }

  // RVSC p09: the LV must not cover the RV.
  const fs::path rv = data / "dicom" / "rvsc-p09";
  if (fs::is_directory(rv)) {
    io::DicomScan scan = io::scan_dicom(rv / "P09dicom");
    const auto series = io::assemble_series(std::move(scan.frames));
    const io::AssembledSeries& s = series.front();
    std::cout << "\nRVSC p09: share of the expert RV endocardial contour's area covered by our LV "
                 "cavity (goal <= 2 %)\n";
    double worst = 0;
    for (const char* id : {"0020", "0022", "0023"}) {
      int slice = -1, phase = -1;
      for (int p = 0; p < s.phase_count(); ++p)
        for (int k = 0; k < s.slice_count(); ++k) {
          const int f = s.grid[static_cast<std::size_t>(p)][static_cast<std::size_t>(k)];
          if (f >= 0 && fs::path(s.frames[static_cast<std::size_t>(f)].file).filename().string() ==
                            std::string("P09-") + id + ".dcm") {
            slice = k;
            phase = p;
          }
        }
      io::LoadOptions lo;
      lo.slice = slice;
      lo.strict = false;
      std::vector<std::string> w;
      const std::vector<Volume> vols = io::load_volumes(s, lo, &w);
      std::vector<const Volume*> have;
      for (const auto& v : vols) have.push_back(&v);
      int at = 0;
      for (int p = 0; p < phase; ++p)
        at += s.grid[static_cast<std::size_t>(p)][static_cast<std::size_t>(slice)] >= 0;
      const auto seg = segmentation::segment_lv(have, segmentation::locate_lv(have));
      const auto rvc = test::read_xy_contour(rv / "P09contours-manual" /
                                             (std::string("P09-") + id + "-icontour-manual.txt"));
      const auto m = test::rasterise_px(rvc, have[0]->geom.size[0], have[0]->geom.size[1]);
      const auto& lab = seg.labels[static_cast<std::size_t>(at)];
      std::size_t both = 0, n = 0, nl = 0;
      for (std::size_t i = 0; i < m.size(); ++i) {
        both += m[i] && lab.labels[i];
        n += m[i] != 0;
        nl += lab.labels[i] != 0;
      }
      const double pct = 100.0 * static_cast<double>(both) / static_cast<double>(n);
      worst = std::max(worst, pct);
      std::cout << "  P09-" << id << " (slice " << slice << ", " << vols.size() << " phases): LV "
                << f1(nl * have[0]->geom.spacing[0] * have[0]->geom.spacing[1]) << " mm², RV "
                << f1(n * have[0]->geom.spacing[0] * have[0]->geom.spacing[1]) << " mm², overlap "
                << f1(pct) << " % of the RV\n";
    }
    std::cout << "  worst " << f1(worst) << " % (" << (worst <= 2 ? "met" : "NOT met") << ")\n";
  }
  std::cout << (all_met ? "\nall Sunnybrook goals met\n" : "\nnot every Sunnybrook goal met\n");
  return 0;
}
