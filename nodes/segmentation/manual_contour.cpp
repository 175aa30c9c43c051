// nodes/segmentation/manual_contour.cpp — segmentation.ManualContour: contours given as points
// (graph param or JSON file, pixel or patient coordinates, with slice and phase), emitted as one
// ContourStack per phase volume, to start the snakes and to correct them.
#include "nodes/segmentation/manual_contour.hpp"

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "core/graph/node.hpp"
#include "nodes/segmentation/binary_ops.hpp"
#include "nodes/segmentation/bspline_snake.hpp"
#include "nodes/segmentation/snake_propagation.hpp"

namespace cathflow::snake {

namespace {
std::string type_name(const nlohmann::ordered_json& j) {
  return j.type_name();
}
std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
}  // namespace

std::vector<ManualContourSpec> parse_manual_contours(const nlohmann::ordered_json& doc,
                                                     const std::string& default_coordinates,
                                                     const std::string& source) {
  const std::string src = source.empty() ? "" : source + ": ";
  std::string coords = default_coordinates;
  const nlohmann::ordered_json* arr = &doc;
  std::string base = "";
  if (doc.is_object()) {
    if (doc.contains("format") && doc["format"] != "cathflow-contours")
      throw std::invalid_argument(src + "/format: expected \"cathflow-contours\", found " +
                                  doc["format"].dump());
    if (doc.contains("version")) {
      if (!doc["version"].is_number_integer() || doc["version"].get<int>() < 1)
        throw std::invalid_argument(src + "/version: expected a positive integer, found " +
                                    doc["version"].dump());
      if (doc["version"].get<int>() > 1)
        throw std::invalid_argument(
            src + "/version: this build reads contour files of version 1, found version " +
            doc["version"].dump() + " (written by a newer cathflow)");
    }
    if (doc.contains("coordinates")) {
      if (!doc["coordinates"].is_string())
        throw std::invalid_argument(src +
                                    "/coordinates: expected \"pixel\" or \"patient\", found " +
                                    doc["coordinates"].dump());
      coords = doc["coordinates"].get<std::string>();
    }
    if (!doc.contains("contours"))
      throw std::invalid_argument(src +
                                  "expected a \"contours\" array, found an object without one");
    arr = &doc["contours"];
    base = "/contours";
  }
  if (coords != "pixel" && coords != "patient")
    throw std::invalid_argument(src + "/coordinates: expected \"pixel\" or \"patient\", found \"" +
                                coords + "\"");
  if (!arr->is_array())
    throw std::invalid_argument(src + (base.empty() ? "/" : base) +
                                ": expected an array of contours, found " + type_name(*arr));
  std::vector<ManualContourSpec> out;
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const auto& c = (*arr)[i];
    const std::string at = base + "/" + std::to_string(i);
    if (!c.is_object())
      throw std::invalid_argument(src + at + ": expected a contour object, found " + type_name(c));
    ManualContourSpec s;
    s.where = "contour " + std::to_string(i);
    if (c.contains("label")) {
      if (!c["label"].is_string() || c["label"].get<std::string>().empty())
        throw std::invalid_argument(src + at + "/label: expected a non-empty string, found " +
                                    c["label"].dump());
      s.label = c["label"].get<std::string>();
    }
    s.where += " ('" + s.label + "')";
    std::string cc = coords;
    if (c.contains("coordinates")) {
      if (!c["coordinates"].is_string() ||
          (c["coordinates"] != "pixel" && c["coordinates"] != "patient"))
        throw std::invalid_argument(src + at +
                                    "/coordinates: expected \"pixel\" or \"patient\", found " +
                                    c["coordinates"].dump());
      cc = c["coordinates"].get<std::string>();
    }
    s.patient = cc == "patient";
    for (const char* key : {"slice", "phase"}) {
      if (!c.contains(key)) continue;
      if (!c[key].is_number_integer() || c[key].get<long long>() < 0)
        throw std::invalid_argument(src + at + "/" + key +
                                    ": expected a non-negative integer, found " + c[key].dump());
      (std::string(key) == "slice" ? s.slice : s.phase) = c[key].get<int>();
    }
    if (s.slice < 0 && !s.patient)
      throw std::invalid_argument(src + at +
                                  "/slice: pixel coordinates need the slice index, found none");
    if (!c.contains("points") || !c["points"].is_array())
      throw std::invalid_argument(
          src + at + "/points: expected an array of points, found " +
          (c.contains("points") ? type_name(c["points"]) : std::string("nothing")));
    const std::size_t dim = s.patient ? 3 : 2;
    for (std::size_t k = 0; k < c["points"].size(); ++k) {
      const auto& p = c["points"][k];
      bool ok = p.is_array() && p.size() == dim;
      for (std::size_t d = 0; ok && d < dim; ++d)
        ok = p[d].is_number() && std::isfinite(p[d].get<double>());
      if (!ok)
        throw std::invalid_argument(src + at + "/points/" + std::to_string(k) + ": expected " +
                                    (s.patient ? "[x, y, z] in mm" : "[column, row] in pixels") +
                                    ", found " + p.dump());
      s.points.push_back(
          {p[0].get<double>(), p[1].get<double>(), dim == 3 ? p[2].get<double>() : 0.0});
    }
    if (s.points.size() < 3)
      throw std::invalid_argument(src + at + "/points: expected at least 3 points, found " +
                                  std::to_string(s.points.size()));
    out.push_back(std::move(s));
  }
  return out;
}

ContourStack manual_contour_stack(const std::vector<ManualContourSpec>& specs, const Volume& v,
                                  const std::string& source) {
  const std::string src = source.empty() ? "" : source + ": ";
  const auto& g = v.geom;
  const int phase = v.cine.phase_index;
  ContourStack st;
  st.phase_index = phase;
  st.phase_count = v.cine.phase_count;
  st.trigger_time_ms = v.cine.trigger_time_ms;
  st.nominal_interval_ms = v.cine.nominal_interval_ms;
  std::map<int, ContourSlice> slices;
  const Mat4 to_index = inverse(g.index_to_patient);
  for (const auto& s : specs) {
    if (v.cine.phase_count > 0 && s.phase >= v.cine.phase_count)
      throw std::invalid_argument(src + s.where + ": phase " + std::to_string(s.phase) +
                                  " is out of range: the series has phases 0.." +
                                  std::to_string(v.cine.phase_count - 1));
    if (s.phase != phase) continue;
    int slice = s.slice;
    if (slice < 0) {  // patient points without a slice: the slice of the first point
      slice = static_cast<int>(std::lround(to_index.transform_point(s.points[0]).z));
    }
    if (slice < 0 || slice >= g.size[2])
      throw std::invalid_argument(src + s.where + ": slice " + std::to_string(slice) +
                                  " is out of range: expected 0.." + std::to_string(g.size[2] - 1) +
                                  "; " + segmentation::volume_bounds_text(g));
    std::vector<Point2> px;
    for (std::size_t k = 0; k < s.points.size(); ++k) {
      const std::string what = src + s.where + ", point " + std::to_string(k);
      const Point2 q = s.patient ? patient_to_pixel(g, slice, s.points[k], what)
                                 : Point2{s.points[k].x, s.points[k].y};
      if (q.x < -0.5 || q.y < -0.5 || q.x > g.size[0] - 0.5 || q.y > g.size[1] - 0.5)
        throw std::invalid_argument(
            what + ": pixel (" + num(q.x) + ", " + num(q.y) + ") lies outside the " +
            std::to_string(g.size[0]) + "x" + std::to_string(g.size[1]) + " image of slice " +
            std::to_string(slice) + "; " + segmentation::volume_bounds_text(g));
      if (!px.empty() && std::hypot(q.x - px.back().x, q.y - px.back().y) < 1e-9)
        continue;  // repeated
      px.push_back(q);
    }
    if (px.size() >= 2 && std::hypot(px.front().x - px.back().x, px.front().y - px.back().y) < 1e-9)
      px.pop_back();
    if (px.size() < 3)
      throw std::invalid_argument(src + s.where + ": expected at least 3 distinct points, found " +
                                  std::to_string(px.size()));
    if (self_intersects(px))
      throw std::invalid_argument(
          src + s.where + " on slice " + std::to_string(slice) +
          ": the contour intersects itself; expected a simple closed contour");
    const double area_px = std::abs(signed_area(px));
    if (area_px < 1e-6)
      throw std::invalid_argument(
          src + s.where + ": the points enclose no area (collinear), expected a closed contour");
    auto it = slices.find(slice);
    if (it == slices.end()) it = slices.emplace(slice, empty_contour_slice(g, slice)).first;
    for (const auto& c : it->second.contours)
      if (c.label == s.label)
        throw std::invalid_argument(src + s.where + ": slice " + std::to_string(slice) + " phase " +
                                    std::to_string(phase) + " already has a contour labelled '" +
                                    s.label + "'");
    Contour c;
    c.label = s.label;
    for (const auto& q : px) c.control_points.push_back(pixel_to_patient(g, slice, q));
    // Dense samples: the polygon resampled about every half pixel.
    const int n =
        std::max(static_cast<int>(px.size()), static_cast<int>(std::ceil(2 * perimeter(px))));
    for (const auto& q : resample_closed(px, n)) c.samples.push_back(pixel_to_patient(g, slice, q));
    c.note = "manual";
    it->second.contours.push_back(std::move(c));
  }
  for (auto& [k, sl] : slices) st.slices.push_back(std::move(sl));
  return st;
}

namespace {

class ManualContour final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "segmentation.ManualContour",
               "Contours drawn by hand (or by the editor): points in a param or a JSON file, "
               "in pixel or patient coordinates, each with its slice and phase. Emits, for "
               "every phase volume, a ContourStack with that phase's contours (patient mm), to "
               "start segmentation.SnakePropagation or to correct it. Bad contours (outside "
               "the image, fewer than 3 points, self-intersecting, off every slice) are "
               "errors naming the contour.")
        .input("volume", "Volume",
               "a phase volume: gives the geometry and the phase the contours are matched to")
        .output("contours", "ContourStack",
                "the manual contours of the volume's phase (may be empty)")
        .param(ParamDecl::string(
            "contours", "",
            "contours as JSON: {\"coordinates\": \"pixel\"|\"patient\", \"contours\": "
            "[{\"label\": \"lv_endo\", \"slice\": 6, \"phase\": 0, \"points\": [[x, y], ...]}]} "
            "or just the array; used with or instead of `file`"))
        .param(ParamDecl::path("file", "",
                               "a JSON file in the same format (cathflow-contours, version 1)"))
        .param(ParamDecl::choice(
            "coordinates", "pixel", {"pixel", "patient"},
            "coordinates of the points when the JSON does not say: pixel [column, row] "
            "on the slice, or patient [x, y, z] LPS mm"));
  }

  void configure(const Params& p) override {
    const std::string coords = p.get_enum("coordinates");
    specs_.clear();
    const std::string text = p.get_string("contours");
    if (!text.empty()) {
      nlohmann::ordered_json j;
      try {
        j = nlohmann::ordered_json::parse(text);
      } catch (const std::exception& e) {
        throw std::invalid_argument(
            "param 'contours': expected JSON, found text that does not parse: " +
            std::string(e.what()));
      }
      auto v = parse_manual_contours(j, coords, "param 'contours'");
      specs_.insert(specs_.end(), v.begin(), v.end());
    }
    const auto file = p.get_path("file");
    if (!file.empty()) {
      std::ifstream in(file);
      if (!in) throw std::invalid_argument("param 'file': cannot open '" + file.string() + "'");
      nlohmann::ordered_json j;
      try {
        j = nlohmann::ordered_json::parse(in);
      } catch (const std::exception& e) {
        throw std::invalid_argument("file '" + file.string() + "': not valid JSON: " + e.what());
      }
      auto v = parse_manual_contours(j, coords, "file '" + file.string() + "'");
      specs_.insert(specs_.end(), v.begin(), v.end());
      source_ = "file '" + file.string() + "'";
    } else {
      source_ = "param 'contours'";
    }
    if (specs_.empty())
      throw std::invalid_argument(
          "no contours: set param 'contours' or 'file' (expected at least one contour)");
  }

  void process(Context& ctx) override {
    const auto v = ctx.in<Volume>("volume");
    auto st = std::make_shared<ContourStack>(manual_contour_stack(specs_, *v, source_));
    ctx.emit<ContourStack>("contours", std::move(st));
  }

 private:
  std::vector<ManualContourSpec> specs_;
  std::string source_;
};

CATHFLOW_REGISTER_NODE(ManualContour);

}  // namespace
}  // namespace cathflow::snake
