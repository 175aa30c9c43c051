// nodes/report/plan_report.cpp — report.json and report.html of a planning run (see
// plan_report.hpp).
#include "nodes/report/plan_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "core/graph/graph_io.hpp"
#include "core/phantom/phantom_model.hpp"
#include "core/sys/format.hpp"
#include "nodes/report/procedure_report.hpp"

namespace cathflow::report {

namespace {

std::string list_some(const std::vector<std::string>& items, std::size_t n = 6) {
  std::string s;
  for (std::size_t i = 0; i < items.size() && i < n; ++i) s += (i ? "; " : "") + items[i];
  if (items.size() > n) s += "; ... (" + std::to_string(items.size() - n) + " more)";
  return s;
}

// The images came from the phantom (in memory or its DICOM files): io.Phantom stamps them.
bool from_phantom(const CineInfo& c) {
  return c.manufacturer == "cathflow";
}

json patient_block(const PlanInputs& in) {
  json p;
  if (in.labels.empty()) {
    p["source"] = "unknown";
    return p;
  }
  const CineInfo& c = in.labels.begin()->second->cine;
  const bool dicom = !c.series_uid.empty() || !c.patient_name.empty() || !c.patient_id.empty();
  p["source"] = from_phantom(c) ? "phantom" : dicom ? "DICOM" : "unknown";
  p["name"] = c.patient_name;
  p["id"] = c.patient_id;
  p["study_date"] = c.study_date;
  p["study_description"] = c.study_description;
  p["series_description"] = c.series_description;
  p["series_uid"] = c.series_uid;
  p["manufacturer"] = c.manufacturer;
  return p;
}

// Flattens the segmentation summary into (key, text) rows; nested objects as dotted keys.
void flatten(const json& j, const std::string& prefix,
             std::vector<std::pair<std::string, std::string>>& rows) {
  for (const auto& [k, v] : j.items()) {
    const std::string key = prefix.empty() ? k : prefix + "." + k;
    if (prefix.empty() && k == "warnings") continue;
    if (v.is_object()) {
      flatten(v, key, rows);
    } else if (v.is_string()) {
      rows.emplace_back(key, v.get<std::string>());
    } else if (v.is_number_float()) {
      rows.emplace_back(key, num(v.get<double>()));
    } else if (v.is_array() && !v.empty() && v[0].is_array()) {
      continue;  // a matrix (per phase and slice): shown as its own table
    } else if (v.is_array()) {
      std::string s = "[";
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (i) s += ", ";
        s += v[i].is_number_float() ? num(v[i].get<double>())
             : v[i].is_string()     ? v[i].get<std::string>()
                                    : v[i].dump();
      }
      rows.emplace_back(key, s + "]");
    } else {
      rows.emplace_back(key, v.dump());
    }
  }
}

}  // namespace

MeshChecks check_mesh(const Mesh& m) {
  MeshChecks c;
  // Undirected edge -> (uses a->b with a < b, uses b->a).
  std::unordered_map<std::uint64_t, std::pair<int, int>> edges;
  edges.reserve(m.triangles.size() * 2);
  for (const auto& t : m.triangles)
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t a = t[static_cast<std::size_t>(e)],
                          b = t[static_cast<std::size_t>((e + 1) % 3)];
      const std::uint64_t key = (std::uint64_t(std::min(a, b)) << 32) | std::max(a, b);
      auto& u = edges[key];
      (a < b ? u.first : u.second) += 1;
    }
  bool oriented = true;
  for (const auto& [k, u] : edges) {
    const int n = u.first + u.second;
    if (n == 1) ++c.boundary_edges;
    if (n > 2) ++c.nonmanifold_edges;
    if (n == 2 && (u.first != 1 || u.second != 1)) oriented = false;
  }
  // Vertex-manifold: the triangles around each vertex form one fan (their link is connected).
  std::vector<std::vector<std::array<std::uint32_t, 2>>> link(m.vertices.size());
  for (const auto& t : m.triangles)
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t v = t[static_cast<std::size_t>(e)];
      if (v < link.size())
        link[v].push_back(
            {t[static_cast<std::size_t>((e + 1) % 3)], t[static_cast<std::size_t>((e + 2) % 3)]});
    }
  for (const auto& l : link) {
    if (l.size() < 2) continue;
    std::vector<std::uint32_t> ids;
    for (const auto& e : l) ids.insert(ids.end(), e.begin(), e.end());
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    std::vector<std::size_t> parent(ids.size());
    std::iota(parent.begin(), parent.end(), std::size_t(0));
    auto find = [&](std::size_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    auto at = [&](std::uint32_t v) {
      return static_cast<std::size_t>(std::lower_bound(ids.begin(), ids.end(), v) - ids.begin());
    };
    std::size_t groups = ids.size();
    for (const auto& e : l) {
      const std::size_t a = find(at(e[0])), b = find(at(e[1]));
      if (a != b) {
        parent[a] = b;
        --groups;
      }
    }
    if (groups > 1) ++c.nonmanifold_vertices;
  }
  c.closed = !m.triangles.empty() && c.boundary_edges == 0;
  c.manifold = c.nonmanifold_edges == 0 && c.nonmanifold_vertices == 0;
  c.oriented = oriented && c.nonmanifold_edges == 0;
  return c;
}

json build_plan_report(const PlanInputs& in) {
  const PlanChecks& lim = in.checks;
  json r;
  r["format"] = "cathflow-plan-report";
  r["version"] = 1;
  r["patient"] = patient_block(in);
  std::vector<std::string> warnings;

  // Volumes per phase: label voxels x voxel volume (summation of discs), or the meshes'.
  json volumes = json::array();
  // slice areas [phase order][slice]
  std::vector<std::vector<double>> areas;
  std::vector<int> phase_ids;
  if (!in.labels.empty()) {
    r["volume_source"] = "labels";
    for (const auto& [phase, lv] : in.labels) {
      const VolumeGeometry& g = lv->geom;
      if (lv->labels.size() != g.voxel_count())
        throw std::runtime_error("input 'labels': phase " + std::to_string(phase) + " holds " +
                                 std::to_string(lv->labels.size()) + " labels for " +
                                 std::to_string(g.voxel_count()) + " voxels");
      const double pixel_mm2 = g.spacing[0] * g.spacing[1];
      const double voxel_ml = pixel_mm2 * g.spacing[2] / 1000.0;
      std::vector<double> a(static_cast<std::size_t>(g.size[2]), 0.0);
      std::size_t count = 0;
      for (int k = 0; k < g.size[2]; ++k) {
        std::size_t n = 0;
        for (int j = 0; j < g.size[1]; ++j)
          for (int i = 0; i < g.size[0]; ++i) n += lv->at(i, j, k) > 0 ? 1 : 0;
        a[static_cast<std::size_t>(k)] = static_cast<double>(n) * pixel_mm2;
        count += n;
      }
      json v;
      v["phase"] = phase;
      v["trigger_time_ms"] = lv->cine.trigger_time_ms;
      v["volume_ml"] = static_cast<double>(count) * voxel_ml;
      v["voxels"] = count;
      v["slice_area_mm2"] = a;
      volumes.push_back(std::move(v));
      areas.push_back(std::move(a));
      phase_ids.push_back(phase);
    }
  } else if (in.series && !in.series->phases.empty()) {
    r["volume_source"] = "meshes";
    for (std::size_t n = 0; n < in.series->phases.size(); ++n) {
      const Mesh& m = *in.series->phases[n];
      json v;
      v["phase"] = m.phase_index;
      v["trigger_time_ms"] = n < in.series->trigger_times_ms.size() ? in.series->trigger_times_ms[n]
                                                                    : m.trigger_time_ms;
      v["volume_ml"] = enclosed_volume_mm3(m) / 1000.0;
      volumes.push_back(std::move(v));
      phase_ids.push_back(m.phase_index);
    }
  } else {
    r["volume_source"] = "none";
    warnings.push_back("no LV cavity labels and no meshes arrived: no volumes, no EF");
  }

  // Truth, when given and when it fits.
  std::unique_ptr<phantom::HeartModel> truth;
  if (!in.truth.is_null()) {
    try {
      truth = std::make_unique<phantom::HeartModel>(phantom::HeartModel::from_truth(in.truth));
    } catch (const std::exception& e) {
      throw std::runtime_error("truth " + in.truth_source + ": " + e.what());
    }
    for (int p : phase_ids)
      if (p < 0 || p >= truth->phase_count()) {
        warnings.push_back("the truth (" + in.truth_source + ") has " +
                           std::to_string(truth->phase_count()) + " phases but the images have " +
                           "phase " + std::to_string(p) + ": the truth is left out");
        truth.reset();
        break;
      }
  }
  r["truth"] = truth ? json(in.truth_source) : json(nullptr);
  if (truth)
    for (auto& v : volumes) {
      const double t = truth->lv_volume_ml(v["phase"].get<int>());
      v["truth_ml"] = t;
      v["error_percent"] = 100.0 * (v["volume_ml"].get<double>() / t - 1.0);
    }

  // ED = the largest cavity, ES = the smallest.
  r["ed_phase"] = nullptr;
  r["es_phase"] = nullptr;
  r["ejection_fraction"] = nullptr;
  if (volumes.size() >= 2) {
    std::size_t ed = 0, es = 0;
    for (std::size_t i = 1; i < volumes.size(); ++i) {
      if (volumes[i]["volume_ml"].get<double>() > volumes[ed]["volume_ml"].get<double>()) ed = i;
      if (volumes[i]["volume_ml"].get<double>() < volumes[es]["volume_ml"].get<double>()) es = i;
    }
    const double edv = volumes[ed]["volume_ml"].get<double>();
    const double esv = volumes[es]["volume_ml"].get<double>();
    r["ed_phase"] = volumes[ed]["phase"];
    r["es_phase"] = volumes[es]["phase"];
    r["ed_trigger_time_ms"] = volumes[ed]["trigger_time_ms"];
    r["es_trigger_time_ms"] = volumes[es]["trigger_time_ms"];
    r["ejection_fraction"] = json{
        {"edv_ml", edv}, {"esv_ml", esv}, {"ef_percent", edv > 0 ? 100.0 * (edv - esv) / edv : 0}};
    if (truth) {
      double tmax = -1, tmin = 1e300;
      for (int p = 0; p < truth->phase_count(); ++p) {
        tmax = std::max(tmax, truth->lv_volume_ml(p));
        tmin = std::min(tmin, truth->lv_volume_ml(p));
      }
      r["truth_ejection_fraction"] =
          json{{"edv_ml", tmax}, {"esv_ml", tmin}, {"ef_percent", 100.0 * (tmax - tmin) / tmax}};
    }
  } else {
    r["ef_note"] = "EF needs at least two phases";
  }
  r["volumes"] = volumes;

  // Sanity checks.
  json checks;
  checks["volume_range_ml"] = {lim.min_volume_ml, lim.max_volume_ml};
  checks["max_area_jump_percent"] = 100 * lim.max_area_jump;
  checks["min_area_fraction_percent"] = 100 * lim.min_area_fraction;
  {
    std::vector<std::string> out;
    for (const auto& v : volumes) {
      const double ml = v["volume_ml"].get<double>();
      if (ml < lim.min_volume_ml || ml > lim.max_volume_ml)
        out.push_back("phase " + std::to_string(v["phase"].get<int>()) + " " + fixed(ml, 1) +
                      " ml");
    }
    if (!out.empty())
      warnings.push_back("LV cavity outside the plausible " + num(lim.min_volume_ml) + "-" +
                         num(lim.max_volume_ml) + " ml in " + std::to_string(out.size()) + " of " +
                         std::to_string(volumes.size()) + " phases: " + list_some(out));
  }
  if (!areas.empty()) {
    double amax = 0;
    for (const auto& a : areas)
      for (double x : a) amax = std::max(amax, x);
    const double floor_mm2 = lim.min_area_fraction * amax;
    checks["largest_slice_area_mm2"] = amax;
    checks["ignored_below_mm2"] = floor_mm2;
    const std::string ignored = "slice areas below " + num(100 * lim.min_area_fraction) +
                                " % of the largest (" + fixed(floor_mm2, 0) + " mm^2 of " +
                                fixed(amax, 0) +
                                " mm^2), as at the ends of the cavity, are left out of this check; "
                                "between slices, so are pairs with the cavity's end slices";
    auto jump = [&](double a, double b) {
      return a >= floor_mm2 && b >= floor_mm2 && a > 0 && b > 0 &&
             std::max(a, b) / std::min(a, b) - 1.0 > lim.max_area_jump;
    };
    std::vector<std::string> by_slice, by_phase;
    // Between slices, a pair with the cavity's first or last slice of that phase is left out too:
    // with 8-10 mm slices the apex (and the base) taper within one slab, a jump that is anatomy.
    for (std::size_t p = 0; p < areas.size(); ++p) {
      std::size_t first = areas[p].size(), last = 0;
      for (std::size_t k = 0; k < areas[p].size(); ++k)
        if (areas[p][k] > 0) {
          first = std::min(first, k);
          last = k;
        }
      for (std::size_t k = 0; k + 1 < areas[p].size(); ++k)
        if (k != first && k + 1 != last && jump(areas[p][k], areas[p][k + 1]))
          by_slice.push_back("phase " + std::to_string(phase_ids[p]) + " slices " +
                             std::to_string(k) + "/" + std::to_string(k + 1) + " " +
                             fixed(areas[p][k], 0) + " -> " + fixed(areas[p][k + 1], 0) + " mm^2");
    }
    for (std::size_t p = 0; p + 1 < areas.size(); ++p)
      for (std::size_t k = 0; k < areas[p].size() && k < areas[p + 1].size(); ++k)
        if (jump(areas[p][k], areas[p + 1][k]))
          by_phase.push_back("slice " + std::to_string(k) + " phases " +
                             std::to_string(phase_ids[p]) + "/" + std::to_string(phase_ids[p + 1]) +
                             " " + fixed(areas[p][k], 0) + " -> " + fixed(areas[p + 1][k], 0) +
                             " mm^2");
    const std::string pct = num(100 * lim.max_area_jump);
    if (!by_slice.empty())
      warnings.push_back("the cavity's slice area jumps by more than " + pct +
                         " % between neighbouring slices in " + std::to_string(by_slice.size()) +
                         " place(s): " + list_some(by_slice) + " (" + ignored + ")");
    if (!by_phase.empty())
      warnings.push_back("the cavity's slice area jumps by more than " + pct +
                         " % between neighbouring phases in " + std::to_string(by_phase.size()) +
                         " place(s): " + list_some(by_phase) + " (" + ignored + ")");
    checks["area_jumps_between_slices"] = by_slice.size();
    checks["area_jumps_between_phases"] = by_phase.size();
    checks["note"] = ignored;
  }
  {
    std::vector<std::string> touching;
    for (const auto& [phase, lv] : in.labels) {
      const VolumeGeometry& g = lv->geom;
      bool t = false;
      for (int k = 0; k < g.size[2] && !t; ++k)
        for (int j = 0; j < g.size[1] && !t; ++j)
          for (int i = 0; i < g.size[0] && !t; ++i)
            if ((i == 0 || j == 0 || i == g.size[0] - 1 || j == g.size[1] - 1) &&
                lv->at(i, j, k) > 0)
              t = true;
      if (t) touching.push_back(std::to_string(phase));
    }
    if (!touching.empty())
      warnings.push_back("the LV cavity touches the image border in " +
                         std::to_string(touching.size()) + " of " +
                         std::to_string(in.labels.size()) + " phases (phase " +
                         list_some(touching, 10) + "): it has probably leaked beyond the heart");
    checks["border_phases"] = touching.size();
  }
  r["checks"] = checks;

  // Meshes: triangles and checks per phase (the series; the metrics add what they measured).
  json meshes = json::array();
  std::vector<std::string> bad;
  if (in.series) {
    for (std::size_t n = 0; n < in.series->phases.size(); ++n) {
      const Mesh& m = *in.series->phases[n];
      const MeshChecks c = check_mesh(m);
      json e;
      e["phase"] = m.phase_index;
      e["triangles"] = m.triangles.size();
      e["vertices"] = m.vertices.size();
      e["closed"] = c.closed;
      e["manifold"] = c.manifold;
      e["oriented"] = c.oriented;
      e["boundary_edges"] = c.boundary_edges;
      e["nonmanifold_edges"] = c.nonmanifold_edges;
      e["nonmanifold_vertices"] = c.nonmanifold_vertices;
      e["volume_ml"] = enclosed_volume_mm3(m) / 1000.0;
      if (!(c.closed && c.manifold && c.oriented)) bad.push_back(std::to_string(m.phase_index));
      meshes.push_back(std::move(e));
    }
    r["nominal_interval_ms"] = in.series->nominal_interval_ms;
  } else {
    for (const auto& [phase, j] : in.metrics) {
      json e;
      e["phase"] = phase;
      for (const char* k : {"triangles", "vertices", "closed", "manifold", "oriented", "volume_ml"})
        if (j.contains(k)) e[k] = j[k];
      if (!(j.value("closed", false) && j.value("manifold", false) && j.value("oriented", false)))
        bad.push_back(std::to_string(phase));
      meshes.push_back(std::move(e));
    }
  }
  for (auto& e : meshes) {
    const auto it = in.metrics.find(e["phase"].get<int>());
    if (it == in.metrics.end()) continue;
    for (const char* k : {"self_intersecting", "min_angle_deg", "components"})
      if (it->second.contains(k)) e[k] = it->second[k];
  }
  if (!bad.empty())
    warnings.push_back("the mesh is not a closed, oriented 2-manifold in " +
                       std::to_string(bad.size()) + " of " + std::to_string(meshes.size()) +
                       " phases (phase " + list_some(bad, 10) + ")");
  r["meshes"] = meshes;

  // The segmentation's own summary, and its warnings.
  r["segmentation"] = in.segmentation.is_null() ? json(nullptr) : in.segmentation;
  if (in.segmentation.is_object() && in.segmentation.contains("warnings") &&
      in.segmentation["warnings"].is_array())
    for (const auto& w : in.segmentation["warnings"])
      warnings.push_back("segmentation: " + (w.is_string() ? w.get<std::string>() : w.dump()));
  r["localisation_image"] = in.localisation ? json("report_files/localisation.png") : json(nullptr);
  r["warnings"] = warnings;
  return r;
}

std::string plan_volume_svg(const json& report) {
  const json& vols = report["volumes"];
  const int W = 720, H = 330, L = 70, R = 150, T = 30, B = 50;
  const int pw = W - L - R, ph = H - T - B;
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
    << "\" viewBox=\"0 0 " << W << ' ' << H << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<rect x=\"0\" y=\"0\" width=\"" << W << "\" height=\"" << H << "\" fill=\"white\"/>\n";
  if (vols.empty()) {
    s << "<text x=\"" << W / 2 << "\" y=\"" << H / 2
      << "\" text-anchor=\"middle\">no volumes</text></svg>\n";
    return s.str();
  }
  double t0 = 1e300, t1 = -1e300, vmax = 0;
  for (const auto& v : vols) {
    t0 = std::min(t0, v["trigger_time_ms"].get<double>());
    t1 = std::max(t1, v["trigger_time_ms"].get<double>());
    vmax = std::max(vmax, v["volume_ml"].get<double>());
    if (v.contains("truth_ml")) vmax = std::max(vmax, v["truth_ml"].get<double>());
  }
  const bool by_time = t1 > t0;
  auto xval = [&](const json& v) {
    return by_time ? v["trigger_time_ms"].get<double>() : double(v["phase"].get<int>());
  };
  double x0 = by_time ? t0 : 0, x1 = by_time ? t1 : std::max(1.0, double(vols.size() - 1));
  if (x1 <= x0) x1 = x0 + 1;
  const double y1 = vmax > 0 ? vmax * 1.15 : 1;
  auto X = [&](double x) { return L + (x - x0) / (x1 - x0) * pw; };
  auto Y = [&](double y) { return T + ph - y / y1 * ph; };
  s << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << pw << "\" height=\"" << ph
    << "\" fill=\"none\" stroke=\"#888\"/>\n";
  for (int i = 0; i <= 5; ++i) {
    const double yv = y1 * i / 5, xv = x0 + (x1 - x0) * i / 5;
    s << "<line x1=\"" << L << "\" x2=\"" << L + pw << "\" y1=\"" << fixed(Y(yv), 1) << "\" y2=\""
      << fixed(Y(yv), 1) << "\" stroke=\"#e6e6e6\"/>\n";
    s << "<text x=\"" << L - 6 << "\" y=\"" << fixed(Y(yv) + 4, 1) << "\" text-anchor=\"end\">"
      << fixed(yv, 0) << "</text>\n";
    s << "<text x=\"" << fixed(X(xv), 1) << "\" y=\"" << T + ph + 18 << "\" text-anchor=\"middle\">"
      << fixed(xv, by_time ? 0 : 1) << "</text>\n";
  }
  s << "<text x=\"" << L + pw / 2 << "\" y=\"" << H - 10 << "\" text-anchor=\"middle\">"
    << (by_time ? "trigger time after the R wave (ms)" : "phase") << "</text>\n";
  s << "<text x=\"10\" y=\"18\">LV cavity volume (ml)</text>\n";
  auto polyline = [&](const char* key, const char* colour, const char* dash) {
    s << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2\"" << dash
      << " points=\"";
    for (const auto& v : vols)
      if (v.contains(key))
        s << fixed(X(xval(v)), 1) << ',' << fixed(Y(v[key].get<double>()), 1) << ' ';
    s << "\"/>\n";
  };
  const bool has_truth = vols.front().contains("truth_ml");
  if (has_truth) polyline("truth_ml", "#777", " stroke-dasharray=\"5,4\"");
  polyline("volume_ml", "#1f5fb4", "");
  for (const auto& v : vols)
    s << "<circle cx=\"" << fixed(X(xval(v)), 1) << "\" cy=\""
      << fixed(Y(v["volume_ml"].get<double>()), 1) << "\" r=\"3\" fill=\"#1f5fb4\"/>\n";
  auto mark = [&](const char* key, const char* name, const char* colour) {
    if (!report.contains(key) || report[key].is_null()) return;
    const int phase = report[key].get<int>();
    for (const auto& v : vols)
      if (v["phase"].get<int>() == phase) {
        const double cx = X(xval(v)), cy = Y(v["volume_ml"].get<double>());
        s << "<circle class=\"" << name << "\" cx=\"" << fixed(cx, 1) << "\" cy=\"" << fixed(cy, 1)
          << "\" r=\"7\" fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2.5\"/>\n";
        s << "<text x=\"" << fixed(cx, 1) << "\" y=\"" << fixed(cy - 11, 1)
          << "\" text-anchor=\"middle\" fill=\"" << colour << "\" font-weight=\"bold\">" << name
          << "</text>\n";
      }
  };
  mark("ed_phase", "ED", "#c62828");
  mark("es_phase", "ES", "#2e7d32");
  const int lx = L + pw + 14;
  s << "<line x1=\"" << lx << "\" x2=\"" << lx + 22 << "\" y1=\"" << T + 10 << "\" y2=\"" << T + 10
    << "\" stroke=\"#1f5fb4\" stroke-width=\"2\"/><text x=\"" << lx + 28 << "\" y=\"" << T + 14
    << "\">cavity (labels)</text>\n";
  if (has_truth)
    s << "<line x1=\"" << lx << "\" x2=\"" << lx + 22 << "\" y1=\"" << T + 30 << "\" y2=\""
      << T + 30 << "\" stroke=\"#777\" stroke-width=\"2\" stroke-dasharray=\"5,4\"/><text x=\""
      << lx + 28 << "\" y=\"" << T + 34 << "\">truth</text>\n";
  s << "</svg>\n";
  return s.str();
}

std::vector<std::filesystem::path> write_plan_report(const std::filesystem::path& dir,
                                                     const PlanInputs& in, const json& report) {
  std::vector<std::filesystem::path> written;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec)
    throw std::runtime_error("report: cannot create folder '" + dir.string() +
                             "': " + ec.message());
  std::string png;
  if (in.localisation) {
    png = encode_png(*in.localisation);
    std::filesystem::create_directories(dir / "report_files", ec);
    if (ec)
      throw std::runtime_error("report: cannot create folder '" + (dir / "report_files").string() +
                               "': " + ec.message());
    write_file_atomic(dir / "report_files" / "localisation.png", png);
    written.push_back(dir / "report_files" / "localisation.png");
  }
  write_file_atomic(dir / "report.json", report.dump(2) + "\n");
  written.push_back(dir / "report.json");

  const json& pat = report["patient"];
  const std::string source = pat.value("source", std::string("unknown"));
  const bool truth = !report["truth"].is_null();
  auto str = [](const json& j, const char* k) {
    return j.contains(k) && j[k].is_string() ? j[k].get<std::string>() : std::string();
  };
  std::ostringstream h;
  h << "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
       "<title>cathflow plan report</title><style>"
       "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
       "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
       "text-align:right}th{background:#f2f2f2}td:first-child{text-align:left}"
       ".warn{color:#b45309}.bad{color:#c62828;font-weight:bold}"
       "figure{margin:1em 0}img{max-width:100%;border:1px solid #ddd}"
       "figcaption{font-size:90%;color:#555}</style></head><body>\n";
  h << "<h1>cathflow plan report</h1>\n";
  if (source == "DICOM")
    h << "<p class=\"source\">Built from <b>patient data</b> (DICOM).</p>\n";
  else if (source == "phantom")
    h << "<p class=\"source\">Built from the <b>built-in phantom</b> (synthetic images).</p>\n";
  else
    h << "<p class=\"source\">Image source unknown.</p>\n";
  h << "<table class=\"patient\"><tr><th>patient name</th><td>" << html_escape(str(pat, "name"))
    << "</td></tr><tr><th>patient id</th><td>" << html_escape(str(pat, "id"))
    << "</td></tr><tr><th>study date</th><td>" << html_escape(str(pat, "study_date"))
    << "</td></tr><tr><th>study description</th><td>" << html_escape(str(pat, "study_description"))
    << "</td></tr><tr><th>series description</th><td>"
    << html_escape(str(pat, "series_description")) << "</td></tr></table>\n";

  // Warnings first: what the reader must know before trusting the numbers.
  h << "<h2>Warnings</h2>\n";
  if (report["warnings"].empty())
    h << "<p>None: every sanity check passed.</p>\n";
  else {
    h << "<ul class=\"warnings\">\n";
    for (const auto& w : report["warnings"])
      h << "<li class=\"warn\">" << html_escape(w.get<std::string>()) << "</li>\n";
    h << "</ul>\n";
  }
  if (report["checks"].contains("note"))
    h << "<p>Checks: the cavity within "
      << num(report["checks"]["volume_range_ml"][0].get<double>()) << "&ndash;"
      << num(report["checks"]["volume_range_ml"][1].get<double>())
      << " ml; no slice area jump above "
      << num(report["checks"]["max_area_jump_percent"].get<double>())
      << " % between neighbouring slices or phases ("
      << html_escape(report["checks"]["note"].get<std::string>())
      << "); the cavity clear of the image border.</p>\n";

  // Volumes, ED, ES, EF.
  h << "<h2>LV volume over the cardiac cycle</h2>\n";
  h << "<figure>" << plan_volume_svg(report)
    << "<figcaption>LV cavity volume per phase (label voxels &times; voxel volume: summation of "
       "discs), ED (largest) and ES (smallest) marked"
    << (truth ? "; dashed: the phantom's truth" : "") << ".</figcaption></figure>\n";
  h << "<table class=\"ef\">";
  if (report["ejection_fraction"].is_null()) {
    h << "<tr><th>EF</th><td>" << html_escape(report.value("ef_note", std::string()))
      << "</td></tr>";
  } else {
    const json& e = report["ejection_fraction"];
    h << "<tr><th></th><th>phase</th><th>trigger (ms)</th><th>volume (ml)</th>"
      << (truth ? "<th>truth (ml)</th>" : "") << "</tr>";
    const json& te = truth ? report["truth_ejection_fraction"] : json();
    h << "<tr><td>ED</td><td>" << report["ed_phase"].get<int>() << "</td><td>"
      << fixed(report["ed_trigger_time_ms"].get<double>(), 0) << "</td><td>"
      << fixed(e["edv_ml"].get<double>(), 1) << "</td>"
      << (truth ? "<td>" + fixed(te["edv_ml"].get<double>(), 1) + "</td>" : "") << "</tr>";
    h << "<tr><td>ES</td><td>" << report["es_phase"].get<int>() << "</td><td>"
      << fixed(report["es_trigger_time_ms"].get<double>(), 0) << "</td><td>"
      << fixed(e["esv_ml"].get<double>(), 1) << "</td>"
      << (truth ? "<td>" + fixed(te["esv_ml"].get<double>(), 1) + "</td>" : "") << "</tr>";
    h << "<tr><td>EF</td><td></td><td></td><td>" << fixed(e["ef_percent"].get<double>(), 1)
      << " %</td>" << (truth ? "<td>" + fixed(te["ef_percent"].get<double>(), 1) + " %</td>" : "")
      << "</tr>";
  }
  h << "</table>\n";
  h << "<table class=\"volumes\"><tr><th>phase</th><th>trigger (ms)</th><th>volume (ml)</th>"
    << (truth ? "<th>truth (ml)</th><th>error</th>" : "") << "</tr>\n";
  for (const auto& v : report["volumes"]) {
    h << "<tr><td>" << v["phase"].get<int>() << "</td><td>"
      << fixed(v["trigger_time_ms"].get<double>(), 1) << "</td><td>"
      << fixed(v["volume_ml"].get<double>(), 1) << "</td>";
    if (v.contains("truth_ml"))
      h << "<td>" << fixed(v["truth_ml"].get<double>(), 1) << "</td><td>"
        << (v["error_percent"].get<double>() >= 0 ? "+" : "")
        << fixed(v["error_percent"].get<double>(), 1) << " %</td>";
    h << "</tr>\n";
  }
  h << "</table>\n";

  // Meshes.
  h << "<h2>Phase meshes</h2>\n";
  if (report["meshes"].empty())
    h << "<p>No meshes arrived.</p>\n";
  else {
    if (report.contains("nominal_interval_ms"))
      h << "<p>Nominal RR interval of the series: "
        << (report["nominal_interval_ms"].get<double>() > 0
                ? num(report["nominal_interval_ms"].get<double>()) + " ms"
                : std::string("unknown"))
        << ".</p>\n";
    h << "<table class=\"meshes\"><tr><th>phase</th><th>triangles</th><th>vertices</th>"
         "<th>closed</th><th>manifold</th><th>oriented</th><th>mesh volume (ml)</th>"
         "<th>self-intersecting</th><th>min angle (deg)</th></tr>\n";
    auto yes = [](const json& e, const char* k) -> std::string {
      if (!e.contains(k)) return "";
      return e[k].get<bool>() ? "yes" : "<span class=\"bad\">NO</span>";
    };
    for (const auto& e : report["meshes"]) {
      h << "<tr><td>" << e["phase"].get<int>() << "</td><td>"
        << (e.contains("triangles") ? e["triangles"].dump() : "") << "</td><td>"
        << (e.contains("vertices") ? e["vertices"].dump() : "") << "</td><td>" << yes(e, "closed")
        << "</td><td>" << yes(e, "manifold") << "</td><td>" << yes(e, "oriented") << "</td><td>"
        << (e.contains("volume_ml") ? fixed(e["volume_ml"].get<double>(), 1) : "") << "</td><td>"
        << (e.contains("self_intersecting") ? (e["self_intersecting"].get<bool>() ? "YES" : "no")
                                            : "")
        << "</td><td>"
        << (e.contains("min_angle_deg") ? fixed(e["min_angle_deg"].get<double>(), 1) : "")
        << "</td></tr>\n";
    }
    h << "</table>\n";
  }

  // Segmentation.
  h << "<h2>Segmentation</h2>\n";
  if (report["segmentation"].is_object()) {
    std::vector<std::pair<std::string, std::string>> rows;
    flatten(report["segmentation"], "", rows);
    h << "<table class=\"segmentation\">\n";
    for (const auto& [k, v] : rows)
      h << "<tr><td>" << html_escape(k) << "</td><td>" << html_escape(v) << "</td></tr>\n";
    h << "</table>\n";
    // The cavity's area on each LV slice at ED and ES (the basal rule reads the change).
    const json& seg = report["segmentation"];
    if (seg.contains("area_mm2") && seg["area_mm2"].is_array() && seg.contains("slices") &&
        report["ed_phase"].is_number_integer() && report["es_phase"].is_number_integer()) {
      const auto ed = report["ed_phase"].get<std::size_t>();
      const auto es = report["es_phase"].get<std::size_t>();
      const json& a = seg["area_mm2"];
      if (ed < a.size() && es < a.size()) {
        h << "<table class=\"slices\"><tr><th>LV slice</th><th>ED area (cm²)</th><th>ES area "
             "(cm²)</th><th>ED to ES</th></tr>\n";
        for (const auto& k : seg["slices"]) {
          const auto kk = k.get<std::size_t>();
          if (kk >= a[ed].size() || kk >= a[es].size()) continue;
          const double ae = a[ed][kk].get<double>() / 100, as = a[es][kk].get<double>() / 100;
          h << "<tr><td>" << kk << "</td><td>" << fixed(ae, 1) << "</td><td>" << fixed(as, 1)
            << "</td><td>" << (ae > 0 ? fixed(100 * (as - ae) / ae, 0) + " %" : "")
            << "</td></tr>\n";
        }
        h << "</table>\n";
      }
    }
  } else {
    h << "<p>No segmentation summary arrived.</p>\n";
  }
  if (!png.empty())
    h << "<figure><img alt=\"LV localisation\" src=\"data:image/png;base64," << base64(png)
      << "\"><figcaption>The LV seed on the mid slice (report_files/localisation.png)."
         "</figcaption></figure>\n";
  if (truth) h << "<p>Truth: " << html_escape(report["truth"].get<std::string>()) << ".</p>\n";
  h << "<p>report.json holds every figure above as data.</p></body></html>\n";
  write_file_atomic(dir / "report.html", h.str());
  written.push_back(dir / "report.html");
  return written;
}

}  // namespace cathflow::report
