// nodes/report/procedure_report.cpp — report.json, report.html and the PNG plots of a procedure
// run (see procedure_report.hpp).
#include "nodes/report/procedure_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "core/graph/graph_io.hpp"

namespace cathflow::report {

namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double idx = p / 100.0 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(idx));
  const auto hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (v[hi] - v[lo]) * (idx - static_cast<double>(lo));
}

double round_to(double v, int digits) {
  const double f = std::pow(10.0, digits);
  return std::round(v * f) / f;
}

json goal(std::string id, std::string what, double value, std::string goal_text, bool pass) {
  return json{{"id", std::move(id)},
              {"what", std::move(what)},
              {"value", value},
              {"goal", std::move(goal_text)},
              {"pass", pass}};
}

std::string fmt(double v, int digits = 1) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

cv::Mat to_mat(const Image2D& img) {
  if (img.width <= 0 || img.height <= 0 ||
      img.pixels.size() < static_cast<std::size_t>(img.width) * img.height * img.channels)
    throw std::invalid_argument("report: figure image is empty or smaller than its size");
  const int type = img.channels == 1 ? CV_8UC1 : img.channels == 3 ? CV_8UC3 : CV_8UC4;
  cv::Mat m(img.height, img.width, type, const_cast<std::uint8_t*>(img.pixels.data()));
  cv::Mat bgr;
  if (img.channels == 1)
    bgr = m.clone();
  else if (img.channels == 3)
    cv::cvtColor(m, bgr, cv::COLOR_RGB2BGR);
  else
    cv::cvtColor(m, bgr, cv::COLOR_RGBA2BGR);
  return bgr;
}

Image2D from_mat_bgr(const cv::Mat& bgr) {
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  Image2D img;
  img.width = rgb.cols;
  img.height = rgb.rows;
  img.channels = 3;
  img.pixels.assign(rgb.data, rgb.data + rgb.total() * 3);
  return img;
}

// A small line/bar chart canvas with axes, ticks and a legend (OpenCV Hershey text).
struct Chart {
  cv::Mat img;
  cv::Rect area;
  double x0, x1, y0, y1;
  Chart(int w, int h, double xa, double xb, double ya, double yb, const std::string& title,
        const std::string& xlabel, const std::string& ylabel)
      : img(h, w, CV_8UC3, cv::Scalar(255, 255, 255)),
        area(80, 70, w - 360, h - 130),
        x0(xa),
        x1(xb),
        y0(ya),
        y1(yb) {
    cv::putText(img, title, {8, 26}, cv::FONT_HERSHEY_SIMPLEX, 0.65, {20, 20, 20}, 1, cv::LINE_AA);
    cv::rectangle(img, area, {90, 90, 90}, 1);
    for (int i = 0; i <= 5; ++i) {
      const double yv = y0 + (y1 - y0) * i / 5.0;
      const int y = py(yv);
      cv::line(img, {area.x, y}, {area.x + area.width, y}, {230, 230, 230}, 1);
      cv::putText(img, fmt(yv, std::abs(y1 - y0) < 5 ? 2 : 0), {8, y + 5}, cv::FONT_HERSHEY_SIMPLEX,
                  0.42, {60, 60, 60}, 1, cv::LINE_AA);
      const double xv = x0 + (x1 - x0) * i / 5.0;
      const int x = px(xv);
      cv::putText(img, fmt(xv, 0), {x - 12, area.y + area.height + 20}, cv::FONT_HERSHEY_SIMPLEX,
                  0.42, {60, 60, 60}, 1, cv::LINE_AA);
    }
    cv::putText(img, xlabel, {area.x + area.width / 2 - 60, area.y + area.height + 45},
                cv::FONT_HERSHEY_SIMPLEX, 0.5, {40, 40, 40}, 1, cv::LINE_AA);
    cv::putText(img, ylabel, {8, area.y - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {40, 40, 40}, 1,
                cv::LINE_AA);
  }
  int px(double x) const {
    return area.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * area.width));
  }
  int py(double y) const {
    return area.y + area.height - static_cast<int>(std::lround((y - y0) / (y1 - y0) * area.height));
  }
  void legend(int row, const std::string& text, const cv::Scalar& c) {
    const int x = area.x + area.width + 20, y = area.y + 20 + row * 22;
    cv::line(img, {x, y - 4}, {x + 24, y - 4}, c, 2, cv::LINE_AA);
    cv::putText(img, text, {x + 30, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {30, 30, 30}, 1,
                cv::LINE_AA);
  }
};

const cv::Scalar kColours[] = {{200, 90, 20}, {30, 120, 230}, {40, 160, 60}, {150, 60, 170}};

}  // namespace

std::string html_escape(const std::string& s) {
  std::string r;
  for (char c : s) {
    switch (c) {
      case '&':
        r += "&amp;";
        break;
      case '<':
        r += "&lt;";
        break;
      case '>':
        r += "&gt;";
        break;
      case '"':
        r += "&quot;";
        break;
      default:
        r += c;
    }
  }
  return r;
}

std::string base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(in[i]) << 16) |
                       (static_cast<unsigned char>(in[i + 1]) << 8) |
                       static_cast<unsigned char>(in[i + 2]);
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += k[(v >> 6) & 63];
    out += k[v & 63];
  }
  if (i + 1 == in.size()) {
    const unsigned v = static_cast<unsigned char>(in[i]) << 16;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == in.size()) {
    const unsigned v =
        (static_cast<unsigned char>(in[i]) << 16) | (static_cast<unsigned char>(in[i + 1]) << 8);
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += k[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

json rpeak_figures(const std::vector<RPeak>& detected, const std::vector<RPeak>& truth,
                   double window_s, double learning_s) {
  if (truth.empty()) return nullptr;
  std::vector<std::int64_t> t;
  for (const auto& p : truth) t.push_back(p.time_ns);
  std::sort(t.begin(), t.end());
  std::vector<char> used(t.size(), 0);
  const auto win = static_cast<std::int64_t>(window_s * 1e9);
  std::size_t tp = 0;
  std::vector<double> latency_ms;
  const std::int64_t t_first = t.empty() ? 0 : t.front();
  for (const auto& d : detected) {
    if (static_cast<double>(d.time_ns - t_first) / 1e9 >= learning_s)
      latency_ms.push_back(static_cast<double>(d.decision_time_ns - d.time_ns) / 1e6);
    auto it = std::lower_bound(t.begin(), t.end(), d.time_ns - win);
    std::size_t best = t.size();
    std::int64_t best_dt = win + 1;
    for (; it != t.end() && *it <= d.time_ns + win; ++it) {
      const auto k = static_cast<std::size_t>(it - t.begin());
      const std::int64_t dt = std::llabs(*it - d.time_ns);
      if (!used[k] && dt < best_dt) {
        best = k;
        best_dt = dt;
      }
    }
    if (best < t.size()) {
      used[best] = 1;
      ++tp;
    }
  }
  const std::size_t fp = detected.size() - tp, fn = t.size() - tp;
  json j;
  j["true_beats"] = t.size();
  j["detected"] = detected.size();
  j["tp"] = tp;
  j["fp"] = fp;
  j["fn"] = fn;
  j["match_window_ms"] = window_s * 1e3;
  j["sensitivity_percent"] = t.empty() ? 0.0 : 100.0 * static_cast<double>(tp) / t.size();
  j["positive_predictivity_percent"] =
      detected.empty() ? 0.0 : 100.0 * static_cast<double>(tp) / detected.size();
  j["latency_rule"] = "beats from " + fmt(learning_s, 1) +
                      " s after the first true beat (the detector learns its thresholds before)";
  j["decision_latency_ms"] = json{{"p50", round_to(percentile(latency_ms, 50), 2)},
                                  {"p95", round_to(percentile(latency_ms, 95), 2)},
                                  {"max", round_to(percentile(latency_ms, 100), 2)}};
  return j;
}

json phase_agreement(const std::map<std::int64_t, CardiacPhase>& computed,
                     const std::map<std::int64_t, CardiacPhase>& truth,
                     const std::vector<RPeak>& rpeaks_truth) {
  if (computed.empty() || truth.empty()) return nullptr;
  std::int64_t from = 0;
  std::string from_rule = "all frames";
  if (rpeaks_truth.size() >= 3) {
    std::vector<std::int64_t> t;
    for (const auto& p : rpeaks_truth) t.push_back(p.time_ns);
    std::sort(t.begin(), t.end());
    from = t[2];
    from_rule = "frames after the first two beats (from the third true R-peak)";
  }
  std::size_t n = 0, exact = 0, within1 = 0, stale = 0;
  for (const auto& [ts, c] : computed) {
    if (ts < from) continue;
    auto it = truth.find(ts);
    if (it == truth.end()) continue;
    ++n;
    if (c.stale) ++stale;
    const int count = std::max(1, it->second.phase_count);
    const int d = std::abs(c.phase_index - it->second.phase_index) % count;
    const int cyc = std::min(d, count - d);
    if (cyc == 0) ++exact;
    if (cyc <= 1) ++within1;
  }
  json j;
  j["rule"] = from_rule;
  j["frames"] = n;
  j["exact"] = exact;
  j["within_one_phase"] = within1;
  j["stale"] = stale;
  j["exact_percent"] = n ? 100.0 * static_cast<double>(exact) / n : 0.0;
  j["within_one_percent"] = n ? 100.0 * static_cast<double>(within1) / n : 0.0;
  return j;
}

json build_report(const ReportInputs& in) {
  json r;
  r["format"] = "cathflow-procedure-report";
  r["version"] = 1;
  json goals = json::array();

  // --- Volumes and ejection fraction -------------------------------------------------------
  json vols = json::array();
  const bool have_truth = in.truth.is_object() && in.truth.contains("phases");
  std::vector<double> truth_v;
  std::vector<double> trig;
  if (have_truth)
    for (const auto& p : in.truth["phases"]) {
      truth_v.push_back(p.value("lv_volume_ml", 0.0));
      trig.push_back(p.value("trigger_time_ms", 0.0));
    }
  std::size_t n_phases = truth_v.size();
  for (const auto& path : in.paths)
    if (!path.phases.empty())
      n_phases = std::max(n_phases, static_cast<std::size_t>(path.phases.rbegin()->first + 1));
  for (std::size_t i = 0; i < n_phases; ++i) {
    json row;
    row["phase"] = i;
    if (i < trig.size())
      row["trigger_time_ms"] = trig[i];
    else
      for (const auto& path : in.paths)
        if (auto it = path.phases.find(static_cast<int>(i)); it != path.phases.end()) {
          row["trigger_time_ms"] = it->second.value("trigger_time_ms", 0.0);
          break;
        }
    if (i < truth_v.size()) row["truth_ml"] = truth_v[i];
    for (const auto& path : in.paths)
      if (auto it = path.phases.find(static_cast<int>(i)); it != path.phases.end()) {
        const double v = it->second.value("volume_ml", 0.0);
        row[path.name + "_ml"] = round_to(v, 3);
        if (i < truth_v.size() && truth_v[i] > 0)
          row[path.name + "_error_percent"] = round_to(100.0 * (v / truth_v[i] - 1.0), 3);
      }
    vols.push_back(std::move(row));
  }
  r["volumes"] = vols;

  auto ef_of = [](const std::vector<double>& v) {
    json j;
    if (v.empty()) return j;
    const double edv = *std::max_element(v.begin(), v.end());
    const double esv = *std::min_element(v.begin(), v.end());
    j["edv_ml"] = round_to(edv, 3);
    j["esv_ml"] = round_to(esv, 3);
    j["ef_percent"] = edv > 0 ? round_to(100.0 * (edv - esv) / edv, 3) : 0.0;
    return j;
  };
  json ef = json::object();
  if (have_truth) ef["truth"] = ef_of(truth_v);
  for (const auto& path : in.paths) {
    if (path.phases.empty()) continue;
    std::vector<double> v;
    for (const auto& [i, m] : path.phases) v.push_back(m.value("volume_ml", 0.0));
    ef[path.name] = ef_of(v);
    if (have_truth && path.phases.size() == truth_v.size()) {
      double worst = 0;
      for (const auto& [i, m] : path.phases)
        if (i < static_cast<int>(truth_v.size()) && truth_v[i] > 0)
          worst = std::max(worst, std::abs(m.value("volume_ml", 0.0) / truth_v[i] - 1.0) * 100);
      goals.push_back(goal(path.name + ".volume_error", path.label + ": worst phase volume error",
                           round_to(worst, 2), "<= 5 %", worst <= 5.0));
      const double d = std::abs(ef[path.name]["ef_percent"].get<double>() -
                                ef["truth"]["ef_percent"].get<double>());
      goals.push_back(goal(path.name + ".ef_error", path.label + ": ejection fraction error",
                           round_to(d, 2), "<= 3 percentage points", d <= 3.0));
    }
  }
  r["ejection_fraction"] = ef;

  // --- Surfaces -----------------------------------------------------------------------------
  json surf = json::object();
  double mc_triangles = 0;
  for (const auto& path : in.paths) {
    if (path.phases.empty()) continue;
    std::vector<double> tri, mean_err, max_err, min_angle;
    bool all_closed = true, all_manifold = true, any_self_x = false;
    for (const auto& [i, m] : path.phases) {
      tri.push_back(m.value("triangles", 0.0));
      min_angle.push_back(m.value("min_angle_deg", 0.0));
      all_closed = all_closed && m.value("closed", false);
      all_manifold = all_manifold && m.value("manifold", false);
      any_self_x = any_self_x || m.value("self_intersecting", false);
      if (m.contains("truth")) {
        mean_err.push_back(m["truth"].value("mean_mm", 0.0));
        max_err.push_back(m["truth"].value("max_mm", 0.0));
      }
    }
    json s;
    s["label"] = path.label;
    s["meshes"] = path.phases.size();
    double tri_sum = 0;
    for (double t : tri) tri_sum += t;
    s["triangles_mean"] = round_to(tri_sum / static_cast<double>(tri.size()), 1);
    s["triangles_min"] = *std::min_element(tri.begin(), tri.end());
    s["triangles_max"] = *std::max_element(tri.begin(), tri.end());
    s["min_angle_deg"] = round_to(*std::min_element(min_angle.begin(), min_angle.end()), 2);
    s["all_closed"] = all_closed;
    s["all_manifold"] = all_manifold;
    s["any_self_intersecting"] = any_self_x;
    if (!mean_err.empty()) {
      double a = 0;
      for (double e : mean_err) a += e;
      s["mean_error_mm"] = round_to(a / static_cast<double>(mean_err.size()), 4);
      s["max_error_mm"] = round_to(*std::max_element(max_err.begin(), max_err.end()), 4);
    }
    if (path.name == "marching_cubes") mc_triangles = s["triangles_mean"].get<double>();
    if (surf.contains("marching_cubes") && path.name != "marching_cubes" &&
        surf["marching_cubes"]["triangles_mean"].get<double>() > 0)
      s["triangles_vs_marching_cubes_percent"] =
          round_to(100 * s["triangles_mean"].get<double>() /
                       surf["marching_cubes"]["triangles_mean"].get<double>(),
                   2);
    surf[path.name] = s;
    goals.push_back(
        goal(path.name + ".closed_manifold", path.label + ": every mesh closed and 2-manifold",
             all_closed && all_manifold ? 1.0 : 0.0, "all", all_closed && all_manifold));
  }
  if (surf.contains("delaunay") && mc_triangles > 0) {
    const double ratio = surf["delaunay"]["triangles_mean"].get<double>() / mc_triangles;
    surf["delaunay"]["triangles_vs_marching_cubes_percent"] = round_to(100 * ratio, 2);
    goals.push_back(goal("delaunay.triangle_ratio",
                         "Delaunay triangles as % of marching cubes' (1.5 x 1.5 x 8 mm)",
                         round_to(100 * ratio, 2), "<= 25 %", ratio <= 0.25));
    if (surf["delaunay"].contains("mean_error_mm")) {
      const double me = surf["delaunay"]["mean_error_mm"].get<double>();
      const double mx = surf["delaunay"]["max_error_mm"].get<double>();
      goals.push_back(goal("delaunay.mean_error", "Delaunay mean surface error (mm)", me,
                           "<= 0.5 mm", me <= 0.5));
      goals.push_back(
          goal("delaunay.max_error", "Delaunay max surface error (mm)", mx, "<= 3 mm", mx <= 3));
    }
    const double ang = surf["delaunay"]["min_angle_deg"].get<double>();
    goals.push_back(goal("delaunay.min_angle", "Delaunay minimum facet angle (deg)", ang,
                         ">= 25 deg", ang >= 25));
  }
  r["surfaces"] = surf;
  // The path feeding the overlay: the one whose meshes the overlay got (same triangles in every
  // phase), else the param.
  r["overlay_mesh_path"] = in.overlay_path;
  r["overlay_mesh_path_from"] = "param overlay_path";
  if (!in.overlay_triangles.empty())
    for (const auto& path : in.paths) {
      if (path.phases.size() != in.overlay_triangles.size()) continue;
      bool same = true;
      std::size_t k = 0;
      for (const auto& [i, m] : path.phases)
        same = same && m.value("triangles", -1.0) == static_cast<double>(in.overlay_triangles[k++]);
      if (same) {
        r["overlay_mesh_path"] = path.name == "mc_decimated" ? "marching_cubes" : path.name;
        r["overlay_mesh_path_from"] = "the series the overlay received";
        break;
      }
    }
  r["patient"] = in.patient;

  // --- Registration -------------------------------------------------------------------------
  json reg = json::object();
  if (in.registration_rms_mm) reg["fiducial_rms_mm"] = round_to(*in.registration_rms_mm, 4);
  if (in.registration_rms_px) reg["fiducial_rms_px"] = round_to(*in.registration_rms_px, 4);
  if (in.correction_mm) reg["correction_translation_mm"] = round_to(*in.correction_mm, 3);
  if (in.correction_deg) reg["correction_rotation_deg"] = round_to(*in.correction_deg, 3);
  r["registration"] = reg;

  // --- ECG ----------------------------------------------------------------------------------
  json rp = rpeak_figures(in.rpeaks, in.rpeaks_truth, in.rpeak_match_window_s, in.rpeak_learning_s);
  if (rp.is_null()) {
    rp = json{{"detected", in.rpeaks.size()}};
  } else {
    goals.push_back(goal("rpeaks.sensitivity", "R-peak sensitivity (%)",
                         round_to(rp["sensitivity_percent"].get<double>(), 2), ">= 99.5 %",
                         rp["sensitivity_percent"].get<double>() >= 99.5));
    goals.push_back(goal("rpeaks.positive_predictivity", "R-peak positive predictivity (%)",
                         round_to(rp["positive_predictivity_percent"].get<double>(), 2),
                         ">= 99.5 %", rp["positive_predictivity_percent"].get<double>() >= 99.5));
    const double p95 = rp["decision_latency_ms"]["p95"].get<double>();
    goals.push_back(goal("rpeaks.latency_p95", "R-peak decision latency p95 (ms)", p95, "<= 250 ms",
                         p95 <= 250));
  }
  r["rpeaks"] = rp;
  if (!in.ecg_mv.empty())
    r["ecg"] = json{
        {"lead", in.ecg_lead},
        {"samples_shown", in.ecg_mv.size()},
        {"seconds_shown",
         round_to(static_cast<double>(in.ecg_time_ns.back() - in.ecg_time_ns.front()) / 1e9, 3)},
        {"figure", "the ECG strip with the detected R-peaks (report.html)"}};
  json ph = phase_agreement(in.phase_computed, in.phase_true, in.rpeaks_truth);
  if (!ph.is_null())
    goals.push_back(goal("cardiac_phase.exact", "frames given the right cardiac phase (%)",
                         round_to(ph["exact_percent"].get<double>(), 2), ">= 99 %",
                         ph["exact_percent"].get<double>() >= 99.0));
  r["cardiac_phase"] = ph;

  // --- Overlay and node times -----------------------------------------------------------------
  json nodes = in.run_summary.is_object() && in.run_summary.contains("nodes")
                   ? in.run_summary["nodes"]
                   : json::object();
  json ov = json::object();
  if (!in.overlay_node.empty() && nodes.contains(in.overlay_node)) {
    const json& o = nodes[in.overlay_node];
    const double calls = o.value("calls", 0.0);
    const double total = o.value("time_ms_total", 0.0);
    ov["node"] = in.overlay_node;
    ov["frames"] = calls;
    ov["render_ms_mean"] = calls > 0 ? round_to(total / calls, 3) : 0.0;
    ov["render_ms_max"] = round_to(o.value("time_ms_max", 0.0), 3);
    ov["sustainable_fps"] = calls > 0 && total > 0 ? round_to(1000.0 * calls / total, 1) : 0.0;
    if (o.contains("latency_ms")) ov["latency_ms"] = o["latency_ms"];
    ov["note"] =
        "render time per frame on this machine's OpenGL (llvmpipe under Xvfb in CI); latency is "
        "on the run clock (0 under the simulated clock, where frames wait for nothing)";
    if (calls > 0)
      goals.push_back(goal("overlay.fps", "overlay frames per second this machine sustains",
                           ov["sustainable_fps"].get<double>(), ">= 30 frames/s",
                           ov["sustainable_fps"].get<double>() >= 30));
  }
  r["overlay"] = ov;
  json times = json::array();
  for (auto it = nodes.begin(); it != nodes.end(); ++it)
    times.push_back(json{{"node", it.key()},
                         {"type", it.value().value("type", "")},
                         {"calls", it.value().value("calls", 0)},
                         {"time_ms_total", round_to(it.value().value("time_ms_total", 0.0), 2)},
                         {"time_ms_max", round_to(it.value().value("time_ms_max", 0.0), 2)},
                         {"errors", it.value().value("errors", 0)}});
  r["nodes"] = times;
  if (in.run_summary.is_object() && in.run_summary.contains("wall_ms"))
    r["wall_ms_at_report"] = round_to(in.run_summary["wall_ms"].get<double>(), 1);

  json figs = json::array();
  for (const auto& f : in.figures)
    figs.push_back(
        json{{"id", f.id}, {"caption", f.caption}, {"file", "report_files/" + f.id + ".png"}});
  r["figures"] = figs;
  r["goals"] = goals;
  bool all = true;
  for (const auto& g : goals) all = all && g["pass"].get<bool>();
  r["all_goals_met"] = all;
  return r;
}

Image2D plot_volume_curve(const json& report) {
  const json& vols = report["volumes"];
  double tmax = 1, vmin = 1e9, vmax = 0;
  std::vector<std::string> series;
  if (!vols.empty() && vols[0].contains("truth_ml")) series.push_back("truth");
  for (const auto& [name, s] : report["surfaces"].items()) series.push_back(name);
  for (const auto& row : vols) {
    tmax = std::max(tmax, row.value("trigger_time_ms", 0.0));
    for (const auto& s : series) {
      const std::string key = s + "_ml";
      if (row.contains(key)) {
        vmin = std::min(vmin, row[key].get<double>());
        vmax = std::max(vmax, row[key].get<double>());
      }
    }
  }
  if (vmax <= vmin) {
    vmin = 0;
    vmax = 1;
  }
  const double pad = (vmax - vmin) * 0.1;
  Chart c(1000, 440, 0, tmax * 1.05, std::floor(vmin - pad), std::ceil(vmax + pad),
          "LV blood-pool volume over the cardiac cycle", "trigger time (ms)", "volume (ml)");
  for (std::size_t k = 0; k < series.size(); ++k) {
    const std::string key = series[k] + "_ml";
    const cv::Scalar col = series[k] == "truth" ? cv::Scalar(40, 40, 40) : kColours[k % 4];
    std::vector<cv::Point> pts;
    for (const auto& row : vols)
      if (row.contains(key))
        pts.emplace_back(c.px(row.value("trigger_time_ms", 0.0)), c.py(row[key].get<double>()));
    if (pts.size() > 1) cv::polylines(c.img, pts, false, col, 2, cv::LINE_AA);
    for (const auto& p : pts) cv::circle(c.img, p, 3, col, cv::FILLED, cv::LINE_AA);
    std::string label = series[k];
    if (report["surfaces"].contains(series[k]))
      label = report["surfaces"][series[k]].value("label", series[k]);
    c.legend(static_cast<int>(k), label, col);
  }
  return from_mat_bgr(c.img);
}

Image2D plot_surfaces(const json& report) {
  const json& surf = report["surfaces"];
  std::vector<std::pair<std::string, json>> rows;
  for (auto it = surf.begin(); it != surf.end(); ++it) rows.emplace_back(it.key(), it.value());
  double tmax = 1, emax = 0.1;
  for (const auto& [n, s] : rows) {
    tmax = std::max(tmax, s.value("triangles_mean", 0.0));
    emax = std::max(emax, s.value("mean_error_mm", 0.0));
  }
  cv::Mat img(90 + 70 * static_cast<int>(rows.size()), 1000, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(img, "Triangles per mesh and mean surface error, per mesh path", {20, 30},
              cv::FONT_HERSHEY_SIMPLEX, 0.65, {20, 20, 20}, 1, cv::LINE_AA);
  const int bar_x = 300, bar_w = 300, err_x = 700, err_w = 200;
  cv::putText(img, "triangles (mean)", {bar_x, 60}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {60, 60, 60}, 1,
              cv::LINE_AA);
  cv::putText(img, "mean error vs truth (mm)", {err_x, 60}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
              {60, 60, 60}, 1, cv::LINE_AA);
  int y = 80;
  for (std::size_t k = 0; k < rows.size(); ++k, y += 70) {
    const json& s = rows[k].second;
    const cv::Scalar col = kColours[k % 4];
    cv::putText(img, s.value("label", rows[k].first), {20, y + 30}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
                {30, 30, 30}, 1, cv::LINE_AA);
    const double t = s.value("triangles_mean", 0.0);
    const int w = static_cast<int>(bar_w * t / tmax);
    cv::rectangle(img, {bar_x, y + 10, std::max(1, w), 30}, col, cv::FILLED);
    cv::putText(img, fmt(t, 0), {bar_x + w + 6, y + 32}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                {30, 30, 30}, 1, cv::LINE_AA);
    if (s.contains("mean_error_mm")) {
      const double e = s["mean_error_mm"].get<double>();
      const int we = static_cast<int>(err_w * e / (emax * 1.2));
      cv::rectangle(img, {err_x, y + 10, std::max(1, we), 30}, col, cv::FILLED);
      cv::putText(img, fmt(e, 3), {err_x + we + 6, y + 32}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                  {30, 30, 30}, 1, cv::LINE_AA);
    }
  }
  return from_mat_bgr(img);
}

std::string encode_png(const Image2D& img) {
  std::vector<uchar> buf;
  if (!cv::imencode(".png", to_mat(img), buf))
    throw std::runtime_error("report: PNG encoding failed");
  return std::string(buf.begin(), buf.end());
}

std::string ecg_strip_svg(const ReportInputs& in) {
  if (in.ecg_mv.empty() || in.ecg_time_ns.size() != in.ecg_mv.size()) return "";
  const int W = 960, H = 220, L = 50, R = 20, T = 20, B = 40;
  const int pw = W - L - R, ph = H - T - B;
  const std::int64_t t0 = in.ecg_time_ns.front(), t1 = std::max(in.ecg_time_ns.back(), t0 + 1);
  float lo = *std::min_element(in.ecg_mv.begin(), in.ecg_mv.end());
  float hi = *std::max_element(in.ecg_mv.begin(), in.ecg_mv.end());
  if (!(hi > lo)) hi = lo + 1;
  auto X = [&](std::int64_t t) { return L + static_cast<double>(t - t0) / (t1 - t0) * pw; };
  auto Y = [&](double v) { return T + ph - (v - lo) / (hi - lo) * ph; };
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
    << "\" viewBox=\"0 0 " << W << ' ' << H << "\" font-family=\"sans-serif\" font-size=\"11\">"
    << "<rect width=\"" << W << "\" height=\"" << H << "\" fill=\"white\"/>"
    << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << pw << "\" height=\"" << ph
    << "\" fill=\"none\" stroke=\"#bbb\"/>\n";
  const double secs = static_cast<double>(t1 - t0) / 1e9;
  for (int i = 0; i <= static_cast<int>(secs); ++i) {
    const double x = L + i / secs * pw;
    s << "<line x1=\"" << fmt(x, 1) << "\" x2=\"" << fmt(x, 1) << "\" y1=\"" << T << "\" y2=\""
      << T + ph << "\" stroke=\"#f0d0d0\"/><text x=\"" << fmt(x, 1) << "\" y=\"" << T + ph + 14
      << "\" text-anchor=\"middle\">" << i << " s</text>\n";
  }
  // The trace, at most two points (min, max) per pixel column.
  s << "<polyline fill=\"none\" stroke=\"#222\" stroke-width=\"1\" points=\"";
  std::size_t i = 0;
  while (i < in.ecg_mv.size()) {
    const int col = static_cast<int>(X(in.ecg_time_ns[i]));
    float a = in.ecg_mv[i], b = in.ecg_mv[i];
    std::size_t j = i;
    while (j < in.ecg_mv.size() && static_cast<int>(X(in.ecg_time_ns[j])) == col) {
      a = std::min(a, in.ecg_mv[j]);
      b = std::max(b, in.ecg_mv[j]);
      ++j;
    }
    s << col << ',' << fmt(Y(a), 1) << ' ' << col << ',' << fmt(Y(b), 1) << ' ';
    i = j;
  }
  s << "\"/>\n";
  auto value_at = [&](std::int64_t t) {
    const auto it = std::lower_bound(in.ecg_time_ns.begin(), in.ecg_time_ns.end(), t);
    const std::size_t k = std::min<std::size_t>(it - in.ecg_time_ns.begin(), in.ecg_mv.size() - 1);
    return in.ecg_mv[k];
  };
  for (const auto& p : in.rpeaks_truth)
    if (p.time_ns >= t0 && p.time_ns <= t1)
      s << "<line class=\"rpeak_truth\" x1=\"" << fmt(X(p.time_ns), 1) << "\" x2=\""
        << fmt(X(p.time_ns), 1) << "\" y1=\"" << T + ph - 12 << "\" y2=\"" << T + ph
        << "\" stroke=\"#777\" stroke-width=\"2\"/>\n";
  int shown = 0;
  for (const auto& p : in.rpeaks)
    if (p.time_ns >= t0 && p.time_ns <= t1) {
      ++shown;
      s << "<circle class=\"rpeak\" cx=\"" << fmt(X(p.time_ns), 1) << "\" cy=\""
        << fmt(Y(value_at(p.time_ns)), 1) << "\" r=\"4\" fill=\"none\" stroke=\"#c62828\" "
        << "stroke-width=\"2\"/>\n";
    }
  s << "<text x=\"" << L << "\" y=\"13\">ECG " << html_escape(in.ecg_lead) << " (mV), " << shown
    << " detected R-peaks (red circles)"
    << (in.rpeaks_truth.empty() ? "" : ", true R-peaks (grey ticks)") << "</text></svg>\n";
  return s.str();
}

namespace {

// A JSON object as a two-column table (nested objects as dotted keys).
void kv_rows(const json& j, const std::string& prefix, std::ostringstream& h) {
  for (const auto& [k, v] : j.items()) {
    const std::string key = prefix.empty() ? k : prefix + "." + k;
    if (v.is_object()) {
      kv_rows(v, key, h);
      continue;
    }
    std::string text;
    if (v.is_number_float())
      text = fmt(v.get<double>(), std::abs(v.get<double>()) >= 100 ? 1 : 3);
    else if (v.is_string())
      text = v.get<std::string>();
    else
      text = v.dump();
    h << "<tr><td>" << html_escape(key) << "</td><td>" << html_escape(text) << "</td></tr>\n";
  }
}

void kv_table(const json& j, std::ostringstream& h, const char* empty_text) {
  if (!j.is_object() || j.empty()) {
    h << "<p>" << empty_text << "</p>\n";
    return;
  }
  json rows = j;
  std::string note;
  if (rows.contains("note") && rows["note"].is_string()) {
    note = rows["note"].get<std::string>();
    rows.erase("note");
  }
  h << "<table><tr><th>figure</th><th>value</th></tr>\n";
  kv_rows(rows, "", h);
  h << "</table>\n";
  if (!note.empty()) h << "<p>" << html_escape(note) << "</p>\n";
}

}  // namespace

std::vector<std::filesystem::path> write_report(const std::filesystem::path& dir,
                                                const ReportInputs& in, const json& report) {
  std::vector<std::filesystem::path> written;
  const auto files = dir / "report_files";
  std::error_code ec;
  std::filesystem::create_directories(files, ec);
  if (ec)
    throw std::runtime_error("report: cannot create folder '" + files.string() +
                             "': " + ec.message());
  std::vector<std::tuple<std::string, std::string, std::string>> images;  // id, caption, png
  auto add = [&](const std::string& id, const std::string& caption, const Image2D& img) {
    std::string png = encode_png(img);
    write_file_atomic(files / (id + ".png"), png);
    written.push_back(files / (id + ".png"));
    images.emplace_back(id, caption, std::move(png));
  };
  add("volume_curve", "LV volume over the cardiac cycle: truth and each mesh path",
      plot_volume_curve(report));
  if (!report["surfaces"].empty())
    add("surfaces", "Triangles per mesh and mean surface error against the analytic truth",
        plot_surfaces(report));
  for (const auto& f : in.figures) add(f.id, f.caption, f.image);

  write_file_atomic(dir / "report.json", report.dump(2) + "\n");
  written.push_back(dir / "report.json");

  std::ostringstream h;
  auto img_tag = [&](const std::string& id) {
    for (const auto& [i, cap, png] : images)
      if (i == id)
        h << "<figure><img alt=\"" << html_escape(cap) << "\" src=\"data:image/png;base64,"
          << base64(png) << "\"><figcaption>" << html_escape(cap) << "</figcaption></figure>\n";
  };
  h << "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
       "<title>cathflow procedure report</title><style>"
       "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
       "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
       "text-align:right}th{background:#f2f2f2}td:first-child{text-align:left}"
       ".pass{color:#1a7f37;font-weight:bold}.fail{color:#c62828;font-weight:bold}"
       "figure{margin:1em 0}img{max-width:100%;border:1px solid #ddd}"
       "figcaption{font-size:90%;color:#555}</style></head><body>\n";
  h << "<h1>cathflow procedure report</h1>\n";
  if (report.contains("patient") && report["patient"].is_object()) {
    const json& pa = report["patient"];
    auto f = [&](const char* k) { return html_escape(pa.value(k, std::string())); };
    if (pa.value("source", std::string()) == "DICOM")
      h << "<p class=\"source\">Built from <b>patient data</b> (DICOM).</p>\n";
    else
      h << "<p class=\"source\">Built from the <b>built-in phantom</b>.</p>\n";
    h << "<table class=\"patient\"><tr><th>patient name</th><td>" << f("name")
      << "</td></tr><tr><th>patient id</th><td>" << f("id")
      << "</td></tr><tr><th>study date</th><td>" << f("study_date")
      << "</td></tr><tr><th>study description</th><td>" << f("study_description")
      << "</td></tr><tr><th>series description</th><td>" << f("series_description")
      << "</td></tr></table>\n";
  }
  h << "<p>From cine MRI to an ECG-synchronised X-ray overlay: per-phase meshes, their accuracy "
       "against the phantom's analytic truth, registration, R-peak detection, cardiac-phase "
       "agreement and timing. The mesh path feeding the overlay: <b>"
    << html_escape(report.value("overlay_mesh_path", std::string("?"))) << "</b>.</p>\n";
  // Goals.
  h << "<h2>Goals</h2><table><tr><th>what</th><th>value</th><th>goal</th><th></th></tr>\n";
  for (const auto& g : report["goals"])
    h << "<tr><td>" << html_escape(g["what"].get<std::string>()) << "</td><td>"
      << fmt(g["value"].get<double>(), 2) << "</td><td>"
      << html_escape(g["goal"].get<std::string>()) << "</td><td class=\""
      << (g["pass"].get<bool>() ? "pass\">met" : "fail\">NOT met") << "</td></tr>\n";
  h << "</table>\n";
  // Volumes.
  h << "<h2>Volumes and ejection fraction</h2>\n";
  img_tag("volume_curve");
  std::vector<std::string> cols;
  for (const auto& [name, s] : report["surfaces"].items()) cols.push_back(name);
  h << "<table><tr><th>phase</th><th>trigger (ms)</th><th>truth (ml)</th>";
  for (const auto& c : cols)
    h << "<th>" << html_escape(report["surfaces"][c].value("label", c)) << " (ml)</th>";
  h << "</tr>\n";
  for (const auto& row : report["volumes"]) {
    h << "<tr><td>" << row["phase"].get<int>() << "</td><td>"
      << fmt(row.value("trigger_time_ms", 0.0), 0) << "</td><td>"
      << (row.contains("truth_ml") ? fmt(row["truth_ml"].get<double>(), 1) : "") << "</td>";
    for (const auto& c : cols) {
      h << "<td>";
      if (row.contains(c + "_ml")) {
        h << fmt(row[c + "_ml"].get<double>(), 1);
        if (row.contains(c + "_error_percent"))
          h << " (" << (row[c + "_error_percent"].get<double>() >= 0 ? "+" : "")
            << fmt(row[c + "_error_percent"].get<double>(), 1) << " %)";
      }
      h << "</td>";
    }
    h << "</tr>\n";
  }
  h << "</table>\n<table><tr><th></th><th>EDV (ml)</th><th>ESV (ml)</th><th>EF (%)</th></tr>\n";
  for (const auto& [name, e] : report["ejection_fraction"].items())
    if (e.contains("ef_percent"))
      h << "<tr><td>"
        << html_escape(name == "truth" ? std::string("truth")
                       : report["surfaces"].contains(name)
                           ? report["surfaces"][name].value("label", name)
                           : name)
        << "</td><td>" << fmt(e["edv_ml"].get<double>(), 1) << "</td><td>"
        << fmt(e["esv_ml"].get<double>(), 1) << "</td><td>" << fmt(e["ef_percent"].get<double>(), 1)
        << "</td></tr>\n";
  h << "</table>\n";
  // Surfaces.
  h << "<h2>Surfaces: adaptive Delaunay against marching cubes</h2>\n";
  img_tag("surfaces");
  h << "<table><tr><th>path</th><th>meshes</th><th>triangles (mean)</th><th>mean error "
       "(mm)</th><th>max error (mm)</th><th>min angle (deg)</th><th>closed, manifold</th></tr>\n";
  for (const auto& [name, s] : report["surfaces"].items())
    h << "<tr><td>" << html_escape(s.value("label", name)) << "</td><td>" << s["meshes"].get<int>()
      << "</td><td>" << fmt(s["triangles_mean"].get<double>(), 0) << "</td><td>"
      << (s.contains("mean_error_mm") ? fmt(s["mean_error_mm"].get<double>(), 3) : "")
      << "</td><td>" << (s.contains("max_error_mm") ? fmt(s["max_error_mm"].get<double>(), 2) : "")
      << "</td><td>" << fmt(s["min_angle_deg"].get<double>(), 1) << "</td><td>"
      << (s["all_closed"].get<bool>() && s["all_manifold"].get<bool>() ? "yes" : "NO")
      << "</td></tr>\n";
  h << "</table>\n";
  // Figures.
  if (!in.figures.empty()) {
    h << "<h2>Figures</h2>\n";
    for (const auto& f : in.figures) img_tag(f.id);
  }
  // Registration, ECG, phase, overlay.
  h << "<h2>Registration</h2>\n";
  kv_table(report["registration"], h, "No registration figures arrived.");
  h << "<h2>R-peak detection</h2>\n";
  if (const std::string svg = ecg_strip_svg(in); !svg.empty())
    h << "<figure>" << svg << "<figcaption>The first "
      << fmt(report["ecg"]["seconds_shown"].get<double>(), 1)
      << " s of the ECG with the R-peaks the detector found.</figcaption></figure>\n";
  kv_table(report["rpeaks"], h, "No R-peaks arrived.");
  h << "<h2>Cardiac phase per X-ray frame</h2>\n";
  kv_table(report["cardiac_phase"], h,
           "No true cardiac phase to compare with (only synthetic X-ray has one).");
  h << "<h2>Overlay</h2>\n";
  kv_table(report["overlay"], h, "No overlay timing (no render.Overlay node ran).");
  h << "<h2>Time per node</h2><table><tr><th>node</th><th>type</th><th>calls</th><th>total "
       "(ms)</th><th>max (ms)</th><th>errors</th></tr>\n";
  for (const auto& n : report["nodes"])
    h << "<tr><td>" << html_escape(n["node"].get<std::string>()) << "</td><td>"
      << html_escape(n["type"].get<std::string>()) << "</td><td>" << n["calls"].dump()
      << "</td><td>" << fmt(n["time_ms_total"].get<double>(), 1) << "</td><td>"
      << fmt(n["time_ms_max"].get<double>(), 1) << "</td><td>" << n["errors"].dump()
      << "</td></tr>\n";
  h << "</table>\n<p>report.json holds every figure above as data.</p></body></html>\n";
  write_file_atomic(dir / "report.html", h.str());
  written.push_back(dir / "report.html");
  return written;
}

}  // namespace cathflow::report
