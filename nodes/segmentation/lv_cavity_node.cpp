// segmentation.LvCavity — the LV blood pool of a bright-blood cine short-axis stack, with no
// settings: automatic localisation (or a user's seed), per-slice ray segmentation that keeps the
// cavity apart from the RV, atria and outflow tracts, and the basal-slice rule. The method is in
// nodes/segmentation/lv_cavity.hpp.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "core/graph/node.hpp"
#include "core/sys/format.hpp"
#include "nodes/segmentation/binary_ops.hpp"
#include "nodes/segmentation/lv_cavity.hpp"

namespace cathflow {
namespace {

using segmentation::LvSeed;

// "auto", or three numbers "x,y,z" (commas or spaces) in patient mm.
bool parse_seed(const std::string& s, Vec3& out) {
  std::string t = s;
  for (char& c : t)
    if (c == ',' || c == ';') c = ' ';
  std::istringstream in(t);
  double v[3];
  if (!(in >> v[0] >> v[1] >> v[2])) return false;
  std::string rest;
  if (in >> rest) return false;
  out = {v[0], v[1], v[2]};
  return true;
}

void write_png_atomic(const std::filesystem::path& path, const Image2D& img) {
  cv::Mat rgb(img.height, img.width, CV_8UC3, const_cast<std::uint8_t*>(img.pixels.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<std::uint8_t> buf;
  if (!cv::imencode(".png", bgr, buf))
    throw std::runtime_error("param 'png': cannot encode '" + path.string() + "'");
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw std::runtime_error("param 'png': cannot write '" + tmp.string() + "'");
    const bool ok = std::fwrite(buf.data(), 1, buf.size(), f) == buf.size();
    if (std::fclose(f) != 0 || !ok) {
      std::filesystem::remove(tmp, ec);
      throw std::runtime_error("param 'png': writing '" + path.string() + "' failed (disk full?)");
    }
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec)
    throw std::runtime_error("param 'png': cannot rename onto '" + path.string() +
                             "': " + ec.message());
}

class LvCavity final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "segmentation.LvCavity",
               "The LV blood pool of a bright-blood (SSFP) cine short-axis stack, with no "
               "settings. Localisation (seed=auto): on the middle half of the slices, bright "
               "components of the temporal mean image (Otsu level x 0.8-1.4, opened by 2-6 mm) "
               "are scored by circularity, how much of a 2-8 mm band around them is dark "
               "(enclosed by myocardium), size and how much their blood area changes over the "
               "cycle, then grouped across slices: the LV is the best group. Segmentation: per "
               "slice and phase, 64 rays from the cavity centre find the compact myocardium "
               "(the first run below half the blood level, then m + 0.25 (blood - m)); rays "
               "far from the neighbouring slice's contour or beyond 1.15 x a robust ellipse "
               "are replaced (no leak into the RV, atria or outflow tracts), each ray is the "
               "median of three neighbouring phases, and the cavity is the convex hull "
               "(papillary muscles and trabeculae count as cavity, as in expert contours). "
               "Basal rule: a ventricle contracts in systole, the atria and outflow tract do "
               "not — towards the base, the LV ends before the first slice whose ED-to-ES "
               "contraction is below max(5 %, 0.35 x the median). Apex: the cavity ends where "
               "no wall is found or it is below 0.7 cm².")
        .collect_input("volume", "Volume", "the phase volumes of the cine stack (a complete set)")
        .output("labels", "LabelVolume",
                "the LV cavity per phase (label 1), as a set in phase order")
        .output("contours", "ContourStack",
                "the LV endocardial contour (label lv_endo) on every LV slice, per phase, as a set")
        .output("summary", "String",
                "JSON (cathflow-lv-segmentation): the seed (patient_mm, slice, pixel, method, "
                "radius_mm, score), the LV slices, the basal and apical rules that ended it, "
                "per phase and slice areas (mm²), and warnings")
        .output("seed_image", "Image2D",
                "the seed slice with the seed (red cross), the localised region (yellow) and "
                "the ED cavity (green)")
        .param(ParamDecl::string(
            "seed", "auto",
            "'auto' (find the LV from the cine itself), or a point in the LV blood pool as "
            "'x,y,z' in patient mm (LPS); `cathflow dicom-info` prints the volume's bounds and the "
            "suggested seed"))
        .param(ParamDecl::string("png", "lv_seed.png",
                                 "where the seed figure is written, relative to --out (empty: "
                                 "not written)"));
  }
  void configure(const Params& p) override {
    seed_text_ = p.get_string("seed");
    if (seed_text_ != "auto" && !parse_seed(seed_text_, seed_))
      throw std::invalid_argument(
          "param 'seed': expected 'auto' or three numbers 'x,y,z' in "
          "patient mm, found '" +
          seed_text_ + "'");
    png_ = p.get_string("png");
  }
  void process(Context& ctx) override {
    const auto set = ctx.input_set("volume");
    std::vector<std::shared_ptr<const Volume>> keep;
    std::vector<const Volume*> phases;
    for (const auto& m : set) {
      keep.push_back(m.as<Volume>());
      phases.push_back(keep.back().get());
    }
    if (phases.empty()) throw std::invalid_argument("input 'volume': an empty set");
    LvSeed seed;
    segmentation::LvSegmentation seg;
    std::vector<std::string> notes;
    if (seed_text_ != "auto") {
      try {
        seed = segmentation::user_seed(*phases[0], seed_);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(std::string("param 'seed': ") + e.what());
      }
      seg = segmentation::segment_lv(phases, seed);
    } else {
      // The best localisation first; the next ones only when its segmentation fails or is not
      // a plausible LV (fewer than two slices of a multi-slice stack, an ED volume outside
      // 10-600 ml on a stack of three or more slices).
      const auto cands = segmentation::locate_lv_candidates(phases, 3);
      const int S = phases[0]->geom.size[2];
      std::string first_error;
      bool have = false;
      for (std::size_t c = 0; c < cands.size(); ++c) {
        try {
          auto trial = segmentation::segment_lv(phases, cands[c]);
          double edv = 0;
          if (trial.ed_phase >= 0)
            for (double a : trial.area_mm2[static_cast<std::size_t>(trial.ed_phase)])
              edv += a * phases[0]->geom.spacing[2] / 1000.0;
          std::string why;
          if (S >= 2 && trial.slices.size() < 2)
            why = "found on " + std::to_string(trial.slices.size()) + " slice(s) only";
          else if (S >= 3 && (edv < 10 || edv > 600))
            why = "an ED volume of " + fixed(edv, 1) + " ml";
          if (why.empty() || !have) {
            seed = cands[c];
            seg = std::move(trial);
            have = true;
          }
          if (why.empty()) break;
          notes.push_back("localisation candidate " + std::to_string(c + 1) + " (slice " +
                          std::to_string(cands[c].slice) + ", pixel " + fixed(cands[c].col, 1) +
                          ", " + fixed(cands[c].row, 1) + ") rejected: " + why);
        } catch (const std::exception& e) {
          if (first_error.empty()) first_error = e.what();
          notes.push_back("localisation candidate " + std::to_string(c + 1) + " (slice " +
                          std::to_string(cands[c].slice) + ") failed: " + e.what());
        }
      }
      if (!have) throw std::runtime_error(first_error);
      if (notes.size() == cands.size())
        notes.push_back(
            "no candidate gave a plausible LV; the best one that ran is shown: "
            "check it, or give a seed");
    }
    for (const auto& n : notes) seg.warnings.push_back(n);
    ctx.progress(0.9);

    json sum;
    sum["format"] = "cathflow-lv-segmentation";
    sum["version"] = 1;
    json js;
    js["method"] = seed.method;
    js["patient_mm"] = {seed.patient_mm.x, seed.patient_mm.y, seed.patient_mm.z};
    js["slice"] = seed.slice;
    js["pixel"] = {seed.col, seed.row};
    js["radius_mm"] = seed.radius_mm;
    if (seed.method == "auto") {
      js["score"] = seed.score;
      js["group_slices"] = seed.group_slices;
    }
    sum["seed"] = js;
    sum["bounds"] = segmentation::volume_bounds_text(phases[0]->geom);
    const json seg_summary = seg.summary();
    for (const auto& [k, v] : seg_summary.items()) sum[k] = v;
    sum["png"] = png_;

    const int ed = seg.ed_phase >= 0 ? seg.ed_phase : 0;
    Image2D fig = segmentation::draw_seed(*phases[static_cast<std::size_t>(ed)], seed, &seg, ed);
    if (!png_.empty() && !ctx.out_dir().empty()) write_png_atomic(ctx.out_dir() / png_, fig);

    const int np = static_cast<int>(seg.labels.size());
    for (int p = 0; p < np; ++p) {
      EmitMeta meta;
      meta.timestamp_ns = set[static_cast<std::size_t>(p)].timestamp_ns;
      meta.seq = set[static_cast<std::size_t>(p)].seq;
      meta.set = SetInfo{set[static_cast<std::size_t>(p)].set.id, p, np};
      ctx.emit<LabelVolume>(
          "labels",
          std::make_shared<const LabelVolume>(std::move(seg.labels[static_cast<std::size_t>(p)])),
          meta);
      ctx.emit<ContourStack>("contours",
                             std::make_shared<const ContourStack>(
                                 std::move(seg.contours[static_cast<std::size_t>(p)])),
                             meta);
    }
    EmitMeta m0;
    m0.timestamp_ns = set[0].timestamp_ns;
    m0.seq = set[0].seq;
    ctx.emit<std::string>("summary", std::make_shared<const std::string>(sum.dump(2)), m0);
    ctx.emit<Image2D>("seed_image", std::make_shared<const Image2D>(std::move(fig)), m0);

    std::ostringstream msg;
    msg << "LV seed (" << seed.method << "): (" << fixed(seed.patient_mm.x, 1) << ", "
        << fixed(seed.patient_mm.y, 1) << ", " << fixed(seed.patient_mm.z, 1) << ") mm, slice "
        << seed.slice << ", pixel (" << fixed(seed.col, 1) << ", " << fixed(seed.row, 1)
        << "); LV on slices ";
    if (!seg.slices.empty()) msg << seg.slices.front() << ".." << seg.slices.back();
    if (seg.warnings.empty()) {
      ctx.info(msg.str());
    } else {
      std::string w = msg.str();
      for (const auto& s : seg.warnings) w += "; " + s;
      ctx.warn(w);
    }
  }

 private:
  std::string seed_text_ = "auto";
  Vec3 seed_;
  std::string png_;
};
CATHFLOW_REGISTER_NODE(LvCavity);

}  // namespace
}  // namespace cathflow
