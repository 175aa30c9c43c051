// cathflow/editor/viewers.cpp — taps, the slice / mesh / overlay / volume-curve viewers and the
// procedure screen. Drawing is ImGui draw lists plus two GL textures (slice, X-ray frame);
// meshes are projected on the CPU and painted back to front, which is plenty for the few
// thousand triangles of a phase mesh.
//
// [SECTION] tap node
// [SECTION] run graph preparation and tap access
// [SECTION] slice view with manual contours
// [SECTION] mesh view and volume curve
// [SECTION] overlay and ECG strip
// [SECTION] procedure screen
#include "editor/viewers.hpp"

#define GLFW_INCLUDE_NONE
#define IMGUI_DEFINE_MATH_OPERATORS
#include <GL/gl.h>
#include <imgui.h>
#include <imgui_internal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <mutex>

#include "core/types/contour.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/signals.hpp"
#include "core/types/volume.hpp"
#include "editor/app.hpp"

namespace cathflow::editor {

// [SECTION] tap node ----------------------------------------------------------------------------

namespace {

class TapNode final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("editor.Tap",
                    "Added by the editor to its own copy of a graph it runs (never saved): holds "
                    "the newest messages of one output so the viewers can show them.")
        .input("in", "Any", "the output being viewed")
        .param(ParamDecl::integer("keep", 64, "how many of the newest messages to hold")
                   .range(1, 100000));
  }
  void configure(const Params& p) override { keep_ = static_cast<std::size_t>(p.get_int("keep")); }
  void process(Context& ctx) override {
    std::lock_guard lk(mutex_);
    messages_.push_back(ctx.input(0));
    if (messages_.size() > keep_) messages_.pop_front();
    ++count_;
    const auto now = std::chrono::steady_clock::now();
    arrivals_.push_back(now);
    while (!arrivals_.empty() && now - arrivals_.front() > std::chrono::seconds(2))
      arrivals_.pop_front();
  }
  std::vector<Message> messages() const {
    std::lock_guard lk(mutex_);
    return {messages_.begin(), messages_.end()};
  }
  std::uint64_t count() const {
    std::lock_guard lk(mutex_);
    return count_;
  }
  double rate_hz() const {
    std::lock_guard lk(mutex_);
    if (arrivals_.size() < 2) return 0;
    const double span = std::chrono::duration<double>(arrivals_.back() - arrivals_.front()).count();
    const double age =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - arrivals_.back()).count();
    return span > 0 && age < 1.0 ? static_cast<double>(arrivals_.size() - 1) / span : 0;
  }

 private:
  mutable std::mutex mutex_;
  std::deque<Message> messages_;
  std::deque<std::chrono::steady_clock::time_point> arrivals_;
  std::size_t keep_ = 64;
  std::uint64_t count_ = 0;
};
CATHFLOW_REGISTER_NODE(TapNode);

int keep_for(const std::string& type) {
  if (type == "XrayFrame" || type == "Image2D") return 2;
  if (type == "EcgSamples") return 256;
  if (type == "Pose" || type == "CardiacPhase" || type == "RPeak" || type == "Projection")
    return 16;
  return 64;  // per-phase data: volumes, contours, meshes
}

}  // namespace

bool is_viewable_type(const std::string& t) {
  static const std::vector<std::string> v = {
      "Volume",     "ContourStack", "Mesh",       "MeshSeries", "XrayFrame",
      "EcgSamples", "CardiacPhase", "Projection", "RPeak",      "Pose"};
  return std::find(v.begin(), v.end(), t) != v.end();
}

// [SECTION] run graph preparation and tap access
// ---------------------------------------------------

void prepare_run_graph(App& app, Graph& g) {
  ViewerState& vs = app.viewers();
  vs.taps.clear();
  std::vector<std::pair<PortRef, std::string>> outs;
  for (const auto& n : g.nodes()) {
    const NodeDecl* d = NodeRegistry::instance().find(n.type);
    if (!d) continue;
    for (const auto& o : d->outputs)
      if (is_viewable_type(o.type)) outs.push_back({PortRef{n.id, o.name}, o.type});
  }
  for (const auto& [ref, type] : outs) {
    const std::string id = g.unique_id("editor_tap");
    g.add_node(id, "editor.Tap", json{{"keep", keep_for(type)}});
    g.add_link(ref, PortRef{id, "in"});
    vs.taps[ref.str()] = id;
  }
}

namespace {

const TapNode* tap_of(App& app, const std::string& port) {
  auto it = app.viewers().taps.find(port);
  if (it == app.viewers().taps.end()) return nullptr;
  auto ex = app.runner().executor();
  if (!ex) return nullptr;
  return dynamic_cast<const TapNode*>(ex->node(it->second));
}

std::vector<Message> tapped(App& app, const std::string& port) {
  const TapNode* t = tap_of(app, port);
  return t ? t->messages() : std::vector<Message>{};
}

/// Tapped outputs of `type` in the document (what a viewer can choose from).
std::vector<std::string> sources_of(App& app, const std::string& type) {
  std::vector<std::string> out;
  for (const auto& n : app.doc().graph().nodes()) {
    const NodeDecl* d = NodeRegistry::instance().find(n.type);
    if (!d) continue;
    for (const auto& o : d->outputs)
      if (o.type == type) out.push_back(n.id + "." + o.name);
  }
  return out;
}

/// A combo choosing among the outputs of the given types; keeps `chosen` valid.
void source_combo(App& app, const char* label, std::string& chosen,
                  const std::vector<std::string>& types) {
  std::vector<std::string> all;
  for (const auto& t : types) {
    auto s = sources_of(app, t);
    all.insert(all.end(), s.begin(), s.end());
  }
  if (std::find(all.begin(), all.end(), chosen) == all.end())
    chosen = all.empty() ? "" : all.front();
  ImGui::SetNextItemWidth(220);
  if (ImGui::BeginCombo(label, chosen.empty() ? "(no such output)" : chosen.c_str())) {
    for (const auto& s : all)
      if (ImGui::Selectable(s.c_str(), s == chosen)) chosen = s;
    ImGui::EndCombo();
  }
}

template <class T>
std::vector<std::shared_ptr<const T>> payloads(const std::vector<Message>& ms) {
  std::vector<std::shared_ptr<const T>> out;
  const PortType* want = port_type_of<T>();
  for (const auto& m : ms)
    if (m.type && want && m.type->cpp_type == want->cpp_type)
      out.push_back(std::static_pointer_cast<const T>(m.payload));
  return out;
}

/// Messages of a set ordered by their set index (phase order), newest set only.
std::vector<Message> by_phase(std::vector<Message> ms) {
  if (ms.empty()) return ms;
  const std::uint64_t last_set = ms.back().set.id;
  std::erase_if(ms, [&](const Message& m) { return m.set.in_set() && m.set.id != last_set; });
  std::stable_sort(ms.begin(), ms.end(),
                   [](const Message& a, const Message& b) { return a.set.index < b.set.index; });
  return ms;
}

void upload_gray(unsigned int& tex, int w, int h, const std::vector<unsigned char>& px) {
  if (!tex) glGenTextures(1, &tex);
  glBindTexture(GL_TEXTURE_2D, tex);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  std::vector<unsigned char> rgba(static_cast<std::size_t>(w) * h * 4);
  for (std::size_t i = 0; i < px.size(); ++i) {
    rgba[i * 4] = rgba[i * 4 + 1] = rgba[i * 4 + 2] = px[i];
    rgba[i * 4 + 3] = 255;
  }
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA, w, h, 0, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
}

ImU32 label_color(const std::string& label) {
  if (label == "lv_endo") return IM_COL32(255, 90, 90, 255);
  if (label == "lv_epi") return IM_COL32(90, 200, 255, 255);
  if (label == "rv_endo") return IM_COL32(120, 255, 120, 255);
  return IM_COL32(255, 180, 60, 255);
}

/// Fits an image of w x h (aspect `aspect` = pixel width / height) into the available area.
void fit(ImVec2 avail, int w, int h, double aspect, ImVec2& size) {
  const double iw = w * aspect, ih = h;
  const double s = std::min(avail.x / iw, avail.y / ih);
  size = {static_cast<float>(iw * s), static_cast<float>(ih * s)};
}

// [SECTION] slice view with manual contours
// ---------------------------------------------------------

json manual_contours_json(const NodeInstance& n) {
  if (!n.params.contains("contours") || !n.params["contours"].is_string()) return json::array();
  const std::string text = n.params["contours"].get<std::string>();
  if (text.empty()) return json::array();
  try {
    return json::parse(text);
  } catch (...) {
    return json();  // null: not JSON; the view says so and leaves it alone
  }
}

void slice_view(App& app) {
  ViewerState& vs = app.viewers();
  source_combo(app, "volume", vs.volume_src, {"Volume"});
  ImGui::SameLine();
  source_combo(app, "contours", vs.contour_src, {"ContourStack"});
  const auto vols = payloads<Volume>(by_phase(tapped(app, vs.volume_src)));
  if (vols.empty()) {
    ImGui::TextDisabled("Run the graph (F5) to see its volumes here.");
    return;
  }
  vs.phase = std::clamp(vs.phase, 0, static_cast<int>(vols.size()) - 1);
  const Volume& v = *vols[static_cast<std::size_t>(vs.phase)];
  const int nz = v.geom.size[2], nx = v.geom.size[0], ny = v.geom.size[1];
  if (vs.slice < 0 || vs.slice >= nz) vs.slice = nz / 2;
  ImGui::SetNextItemWidth(200);
  ImGui::SliderInt("phase", &vs.phase, 0, static_cast<int>(vols.size()) - 1);
  ImGui::SameLine();
  ImGui::SetNextItemWidth(200);
  ImGui::SliderInt("slice", &vs.slice, 0, std::max(0, nz - 1));
  // The ManualContour node whose points are edited here.
  std::vector<std::string> manual;
  for (const auto& n : app.doc().graph().nodes())
    if (n.type == "segmentation.ManualContour") manual.push_back(n.id);
  if (std::find(manual.begin(), manual.end(), vs.manual_node) == manual.end())
    vs.manual_node = manual.empty() ? "" : manual.front();
  ImGui::SameLine();
  ImGui::SetNextItemWidth(160);
  if (ImGui::BeginCombo(
          "edit", vs.manual_node.empty() ? "(add a ManualContour node)" : vs.manual_node.c_str())) {
    for (const auto& m : manual)
      if (ImGui::Selectable(m.c_str(), m == vs.manual_node)) vs.manual_node = m;
    ImGui::EndCombo();
  }
  ImGui::SameLine();
  ImGui::SetNextItemWidth(100);
  if (ImGui::BeginCombo("label", vs.label.c_str())) {
    for (const char* l : {"lv_endo", "lv_epi", "rv_endo"})
      if (ImGui::Selectable(l, vs.label == l)) vs.label = l;
    ImGui::EndCombo();
  }
  // Upload the slice (8-bit, windowed to the slice's range).
  if (vs.slice_tex_for != &v || vs.slice_tex_slice != vs.slice) {
    float lo = 1e30f, hi = -1e30f;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const float x = v.at(i, j, vs.slice);
        lo = std::min(lo, x);
        hi = std::max(hi, x);
      }
    std::vector<unsigned char> px(static_cast<std::size_t>(nx) * ny);
    const float s = hi > lo ? 255.0f / (hi - lo) : 0;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        px[static_cast<std::size_t>(j) * nx + i] =
            static_cast<unsigned char>(std::clamp((v.at(i, j, vs.slice) - lo) * s, 0.0f, 255.0f));
    upload_gray(vs.slice_tex, nx, ny, px);
    vs.slice_tex_for = &v;
    vs.slice_tex_slice = vs.slice;
  }
  ImVec2 size;
  fit(ImGui::GetContentRegionAvail() - ImVec2{0, ImGui::GetFrameHeightWithSpacing()}, nx, ny,
      v.geom.spacing[0] / v.geom.spacing[1], size);
  if (size.x < 16 || size.y < 16) return;
  const ImVec2 o = ImGui::GetCursorScreenPos();
  ImGui::Image(reinterpret_cast<ImTextureID>(static_cast<std::intptr_t>(vs.slice_tex)), size);
  ImGui::SetCursorScreenPos(o);
  ImGui::InvisibleButton("slice_canvas", size,
                         ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight);
  const bool hovered = ImGui::IsItemHovered();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const float sx = size.x / static_cast<float>(nx), sy = size.y / static_cast<float>(ny);
  auto pix_to_screen = [&](double i, double j) {
    return ImVec2{o.x + (static_cast<float>(i) + 0.5f) * sx,
                  o.y + (static_cast<float>(j) + 0.5f) * sy};
  };
  const Mat4 to_index = inverse(v.geom.index_to_patient);
  // Contours a run produced for this phase and slice.
  for (const auto& cs : payloads<ContourStack>(tapped(app, vs.contour_src))) {
    if (cs->phase_index != v.cine.phase_index) continue;
    for (const auto& sl : cs->slices) {
      if (sl.slice_index != vs.slice) continue;
      for (const auto& c : sl.contours) {
        std::vector<ImVec2> pts;
        for (const auto& p : c.samples.empty() ? c.control_points : c.samples) {
          const Vec3 ijk = to_index.transform_point(p);
          pts.push_back(pix_to_screen(ijk.x, ijk.y));
        }
        if (pts.size() >= 2)
          dl->AddPolyline(pts.data(), static_cast<int>(pts.size()), label_color(c.label),
                          ImDrawFlags_Closed, 1.5f);
      }
    }
  }
  // Manual contour points (pixel coordinates) of the chosen node.
  const NodeInstance* mn =
      vs.manual_node.empty() ? nullptr : app.doc().graph().find_node(vs.manual_node);
  if (!mn) {
    ImGui::TextDisabled("Add a segmentation.ManualContour node to draw contours on this view.");
    return;
  }
  json doc = manual_contours_json(*mn);
  if (doc.is_null()) {
    ImGui::TextColored({1, 0.42f, 0.42f, 1},
                       "%s: param 'contours' is not JSON; fix it in the inspector", mn->id.c_str());
    return;
  }
  json arr = doc.is_object() ? doc.value("contours", json::array()) : doc;
  const std::string coords =
      doc.is_object()
          ? doc.value("coordinates", mn->params.value("coordinates", std::string("pixel")))
          : mn->params.value("coordinates", std::string("pixel"));
  if (coords != "pixel") {
    ImGui::TextColored({1, 0.6f, 0.3f, 1},
                       "%s uses patient coordinates: the slice view edits pixel coordinates only",
                       mn->id.c_str());
    return;
  }
  int cur = -1;
  for (std::size_t i = 0; i < arr.size(); ++i) {
    const json& c = arr[i];
    if (!c.is_object()) continue;
    if (c.value("slice", -1) == vs.slice && c.value("phase", 0) == v.cine.phase_index &&
        c.value("label", std::string()) == vs.label)
      cur = static_cast<int>(i);
    if (c.value("slice", -1) != vs.slice || c.value("phase", 0) != v.cine.phase_index ||
        !c.contains("points"))
      continue;
    std::vector<ImVec2> pts;
    for (const auto& p : c["points"])
      if (p.is_array() && p.size() >= 2 && p[0].is_number() && p[1].is_number())
        pts.push_back(pix_to_screen(p[0].get<double>(), p[1].get<double>()));
    const ImU32 col = label_color(c.value("label", std::string()));
    if (pts.size() >= 2)
      dl->AddPolyline(pts.data(), static_cast<int>(pts.size()), col, ImDrawFlags_Closed, 2.0f);
    for (const auto& p : pts)
      dl->AddCircleFilled(p, static_cast<int>(i) == cur ? 4.5f : 3.0f, IM_COL32(255, 230, 90, 255));
  }
  if (app.doc().locked()) return;
  const ImVec2 m = ImGui::GetMousePos();
  const double mi = (m.x - o.x) / sx - 0.5, mj = (m.y - o.y) / sy - 0.5;
  auto nearest = [&]() {
    if (cur < 0) return -1;
    int best = -1;
    float bd = 7.0f * 7.0f;
    const json& pts = arr[static_cast<std::size_t>(cur)]["points"];
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const ImVec2 s = pix_to_screen(pts[k][0].get<double>(), pts[k][1].get<double>());
      const float d = (s.x - m.x) * (s.x - m.x) + (s.y - m.y) * (s.y - m.y);
      if (d < bd) {
        bd = d;
        best = static_cast<int>(k);
      }
    }
    return best;
  };
  bool changed = false;
  if (hovered && ImGui::IsMouseClicked(0)) {
    ++vs.gesture;
    vs.drag_point = nearest();
    if (vs.drag_point < 0) {  // a new point at the end of this slice's contour
      if (cur < 0) {
        arr.push_back(json{{"label", vs.label},
                           {"slice", vs.slice},
                           {"phase", v.cine.phase_index},
                           {"points", json::array()}});
        cur = static_cast<int>(arr.size()) - 1;
      }
      arr[static_cast<std::size_t>(cur)]["points"].push_back(
          json::array({std::round(mi * 10) / 10, std::round(mj * 10) / 10}));
      changed = true;
    }
  } else if (vs.drag_point >= 0 && ImGui::IsMouseDown(0) && cur >= 0) {
    auto& pts = arr[static_cast<std::size_t>(cur)]["points"];
    if (vs.drag_point < static_cast<int>(pts.size()) &&
        (ImGui::GetIO().MouseDelta.x != 0 || ImGui::GetIO().MouseDelta.y != 0)) {
      pts[static_cast<std::size_t>(vs.drag_point)] =
          json::array({std::round(mi * 10) / 10, std::round(mj * 10) / 10});
      changed = true;
    }
  } else if (!ImGui::IsMouseDown(0)) {
    vs.drag_point = -1;
  }
  if (hovered && ImGui::IsMouseClicked(1)) {
    ++vs.gesture;
    if (int k = nearest(); k >= 0) {
      arr[static_cast<std::size_t>(cur)]["points"].erase(static_cast<std::size_t>(k));
      changed = true;
    }
  }
  ImGui::SetCursorScreenPos({o.x, o.y + size.y + 2});
  if (ImGui::SmallButton("copy the run's contour here to correct it")) {
    for (const auto& cs : payloads<ContourStack>(tapped(app, vs.contour_src))) {
      if (cs->phase_index != v.cine.phase_index) continue;
      for (const auto& sl : cs->slices)
        for (const auto& c : sl.contours)
          if (sl.slice_index == vs.slice && c.label == vs.label) {
            json pts = json::array();
            for (const auto& p : c.control_points) {
              const Vec3 ijk = to_index.transform_point(p);
              pts.push_back(
                  json::array({std::round(ijk.x * 10) / 10, std::round(ijk.y * 10) / 10}));
            }
            if (cur < 0) {
              arr.push_back(json{{"label", vs.label},
                                 {"slice", vs.slice},
                                 {"phase", v.cine.phase_index},
                                 {"points", pts}});
            } else {
              arr[static_cast<std::size_t>(cur)]["points"] = pts;
            }
            ++vs.gesture;
            changed = true;
          }
    }
  }
  ImGui::SameLine();
  ImGui::TextDisabled("click: add point, drag: move, right-click: delete  |  %s",
                      vs.slice_status.c_str());
  if (changed) {
    json out = json::object();
    out["coordinates"] = "pixel";
    out["contours"] = arr;
    EditResult r = app.doc().set_param(mn->id, "contours", out.dump(),
                                       "contour#" + std::to_string(vs.gesture));
    vs.slice_status = r ? "" : r.message;
  }
}

// [SECTION] mesh view and volume curve ------------------------------------------------------------

std::vector<std::shared_ptr<const Mesh>> meshes_of(App& app, const std::string& src) {
  const auto ms = tapped(app, src);
  auto series = payloads<MeshSeries>(ms);
  if (!series.empty()) return series.back()->phases;
  return payloads<Mesh>(by_phase(ms));
}

void draw_mesh(ImDrawList* dl, const Mesh& mesh, ImVec2 o, ImVec2 size, float yaw, float pitch,
               Vec3 centre, double radius) {
  const double cy = std::cos(yaw), sy = std::sin(yaw), cp = std::cos(pitch), sp = std::sin(pitch);
  auto rot = [&](const Vec3& p) {
    const Vec3 q{p.x - centre.x, p.y - centre.y, p.z - centre.z};
    const Vec3 a{cy * q.x - sy * q.y, sy * q.x + cy * q.y, q.z};  // about the patient z axis
    return Vec3{a.x, cp * a.y - sp * a.z, sp * a.y + cp * a.z};   // then tilt
  };
  const double s = 0.45 * std::min(size.x, size.y) / std::max(radius, 1e-6);
  std::vector<Vec3> r(mesh.vertices.size());
  for (std::size_t i = 0; i < r.size(); ++i) r[i] = rot(mesh.vertices[i]);
  std::vector<std::pair<double, std::size_t>> order;
  order.reserve(mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tr = mesh.triangles[t];
    order.push_back({r[tr[0]].y + r[tr[1]].y + r[tr[2]].y, t});
  }
  std::sort(order.begin(), order.end(),
            [](auto& a, auto& b) { return a.first > b.first; });  // far first
  const ImVec2 c{o.x + size.x / 2, o.y + size.y / 2};
  auto scr = [&](const Vec3& p) {
    return ImVec2{c.x + static_cast<float>(p.x * s), c.y - static_cast<float>(p.z * s)};
  };
  for (const auto& [d, t] : order) {
    const auto& tr = mesh.triangles[t];
    const Vec3 a = r[tr[0]], b = r[tr[1]], e = r[tr[2]];
    const Vec3 u{b.x - a.x, b.y - a.y, b.z - a.z}, w{e.x - a.x, e.y - a.y, e.z - a.z};
    Vec3 n{u.y * w.z - u.z * w.y, u.z * w.x - u.x * w.z, u.x * w.y - u.y * w.x};
    const double len = std::sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    if (len <= 0) continue;
    const double shade = std::fabs(-n.y / len) * 0.8 + 0.2;  // light from the viewer
    const int g = static_cast<int>(shade * 230);
    dl->AddTriangleFilled(scr(a), scr(b), scr(e),
                          IM_COL32(g, static_cast<int>(g * 0.55), static_cast<int>(g * 0.5), 255));
  }
}

void mesh_view(App& app) {
  ViewerState& vs = app.viewers();
  source_combo(app, "meshes", vs.mesh_src, {"MeshSeries", "Mesh"});
  const auto meshes = meshes_of(app, vs.mesh_src);
  if (meshes.empty()) {
    ImGui::TextDisabled("Run the graph (F5) to see its meshes here.");
    return;
  }
  const int n = static_cast<int>(meshes.size());
  vs.mesh_phase = std::clamp(vs.mesh_phase, 0, n - 1);
  ImGui::SameLine();
  ImGui::Checkbox("play", &vs.play);
  ImGui::SameLine();
  ImGui::SetNextItemWidth(240);
  ImGui::SliderInt("phase", &vs.mesh_phase, 0, n - 1);
  if (vs.play) {
    // Play at the acquisition's timing (RR interval over the phases), else 1 s per cycle.
    const double rr = meshes[0]->nominal_interval_ms > 0 ? meshes[0]->nominal_interval_ms : 1000.0;
    vs.play_clock_ms = std::fmod(vs.play_clock_ms + ImGui::GetIO().DeltaTime * 1000.0, rr);
    vs.mesh_phase = std::clamp(static_cast<int>(vs.play_clock_ms / rr * n), 0, n - 1);
  }
  const Mesh& m = *meshes[static_cast<std::size_t>(vs.mesh_phase)];
  ImGui::SameLine();
  ImGui::TextDisabled("%zu vertices, %zu triangles, %.1f mL", m.vertices.size(), m.triangles.size(),
                      enclosed_volume_mm3(m) / 1000);
  // Centre and size from phase 0, so the heart beats in place.
  Vec3 lo{1e30, 1e30, 1e30}, hi{-1e30, -1e30, -1e30};
  for (const auto& p : meshes[0]->vertices) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  const Vec3 centre{(lo.x + hi.x) / 2, (lo.y + hi.y) / 2, (lo.z + hi.z) / 2};
  const double radius =
      0.5 * std::sqrt((hi.x - lo.x) * (hi.x - lo.x) + (hi.y - lo.y) * (hi.y - lo.y) +
                      (hi.z - lo.z) * (hi.z - lo.z));
  const ImVec2 o = ImGui::GetCursorScreenPos();
  ImVec2 size = ImGui::GetContentRegionAvail();
  if (size.x < 32 || size.y < 32) return;
  ImGui::InvisibleButton("mesh_canvas", size);
  if (ImGui::IsItemActive()) {
    vs.yaw += ImGui::GetIO().MouseDelta.x * 0.01f;
    vs.pitch = std::clamp(vs.pitch + ImGui::GetIO().MouseDelta.y * 0.01f, -1.55f, 1.55f);
  }
  ImDrawList* dl = ImGui::GetWindowDrawList();
  dl->PushClipRect(o, o + size, true);
  dl->AddRectFilled(o, o + size, IM_COL32(18, 18, 22, 255));
  draw_mesh(dl, m, o, size, vs.yaw, vs.pitch, centre, radius);
  dl->PopClipRect();
}

void volume_curve(App& app) {
  ViewerState& vs = app.viewers();
  source_combo(app, "meshes##curve", vs.mesh_src, {"MeshSeries", "Mesh"});
  const auto meshes = meshes_of(app, vs.mesh_src);
  if (meshes.empty()) {
    ImGui::TextDisabled("Run the graph (F5) to plot the volume over the cardiac cycle.");
    return;
  }
  std::vector<float> ml;
  for (const auto& m : meshes) ml.push_back(static_cast<float>(enclosed_volume_mm3(*m) / 1000));
  const auto [mn, mx] = std::minmax_element(ml.begin(), ml.end());
  ImGui::Text("EDV %.1f mL (phase %d)   ESV %.1f mL (phase %d)   EF %.1f %%", *mx,
              static_cast<int>(mx - ml.begin()), *mn, static_cast<int>(mn - ml.begin()),
              *mx > 0 ? 100.0 * (*mx - *mn) / *mx : 0.0);
  const std::string overlay = std::to_string(ml.size()) + " phases, mL";
  ImGui::PlotLines("##volume", ml.data(), static_cast<int>(ml.size()), 0, overlay.c_str(),
                   *mn * 0.95f, *mx * 1.05f, ImGui::GetContentRegionAvail());
}

// [SECTION] overlay and ECG strip
// ------------------------------------------------------------------

struct LiveStatus {
  std::uint64_t frames = 0;
  double fps = 0;
  std::string ecg = "no ECG", phase = "no phase", tracking = "no tracking";
  bool ecg_ok = false, phase_ok = false, tracking_ok = false;
};

LiveStatus live_status(App& app) {
  LiveStatus st;
  ViewerState& vs = app.viewers();
  if (const TapNode* t = tap_of(app, vs.frame_src)) {
    st.frames = t->count();
    st.fps = t->rate_hz();
  }
  for (const auto& src : sources_of(app, "RPeak")) {
    auto ps = payloads<RPeak>(tapped(app, src));
    if (!ps.empty() && ps.back()->rr_s > 0) {
      char b[64];
      std::snprintf(b, sizeof b, "ECG %.0f bpm", 60.0 / ps.back()->rr_s);
      st.ecg = b;
      st.ecg_ok = true;
    }
  }
  if (!st.ecg_ok) {
    for (const auto& src : sources_of(app, "EcgSamples"))
      if (const TapNode* t = tap_of(app, src); t && t->count() > 0) {
        st.ecg = "ECG receiving";
        st.ecg_ok = t->rate_hz() > 0 || !app.runner().running();
      }
  }
  for (const auto& src : sources_of(app, "CardiacPhase")) {
    auto ps = payloads<CardiacPhase>(tapped(app, src));
    if (!ps.empty()) {
      char b[64];
      std::snprintf(b, sizeof b, "phase %d/%d%s", ps.back()->phase_index + 1,
                    ps.back()->phase_count, ps.back()->stale ? " (stale ECG)" : "");
      st.phase = b;
      st.phase_ok = !ps.back()->stale;
    }
  }
  for (const auto& src : sources_of(app, "Pose")) {
    auto ps = payloads<Pose>(tapped(app, src));
    if (!ps.empty()) {
      st.tracking = std::string("tracking ") +
                    (ps.back()->tool.empty() ? "" : ps.back()->tool + " ") +
                    (ps.back()->valid ? "ok" : "LOST");
      st.tracking_ok = ps.back()->valid;
    }
  }
  return st;
}

void ecg_strip(App& app, ImVec2 size) {
  ViewerState& vs = app.viewers();
  auto blocks = payloads<EcgSamples>(tapped(app, vs.ecg_src));
  std::vector<float> y;
  double rate = 0;
  for (const auto& b : blocks) {
    if (b->samples.empty()) continue;
    rate = b->sample_rate_hz;
    y.insert(y.end(), b->samples[0].begin(), b->samples[0].end());
  }
  const std::size_t keep = rate > 0 ? static_cast<std::size_t>(rate * 4) : 2000;  // the last 4 s
  if (y.size() > keep) y.erase(y.begin(), y.end() - static_cast<std::ptrdiff_t>(keep));
  ImGui::PushStyleColor(ImGuiCol_PlotLines, IM_COL32(90, 255, 120, 255));
  ImGui::PlotLines("##ecg", y.data(), static_cast<int>(y.size()), 0,
                   y.empty() ? "no ECG" : "ECG (lead 1, last 4 s)", FLT_MAX, FLT_MAX, size);
  ImGui::PopStyleColor();
}

void overlay_image(App& app, ImVec2 avail) {
  ViewerState& vs = app.viewers();
  auto frames = payloads<XrayFrame>(tapped(app, vs.frame_src));
  const ImVec2 o = ImGui::GetCursorScreenPos();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  if (frames.empty()) {
    dl->AddRectFilled(o, o + avail, IM_COL32(10, 10, 12, 255));
    dl->AddText(
        o + ImVec2{12, 12}, IM_COL32(160, 160, 160, 255),
        app.runner().running() ? "waiting for X-ray frames ..." : "no X-ray frames: start the run");
    ImGui::Dummy(avail);
    return;
  }
  const XrayFrame& f = *frames.back();
  if (vs.frame_tex_for != &f) {
    std::vector<unsigned char> px(f.pixels.size());
    const int shift = std::max(0, f.bits - 8);
    for (std::size_t i = 0; i < px.size(); ++i)
      px[i] = static_cast<unsigned char>(std::min(255, f.pixels[i] >> shift));
    upload_gray(vs.frame_tex, f.width, f.height, px);
    vs.frame_tex_for = &f;
    vs.frame_w = f.width;
    vs.frame_h = f.height;
  }
  ImVec2 size;
  fit(avail, f.width, f.height, 1.0, size);
  const ImVec2 io{o.x + (avail.x - size.x) / 2, o.y};
  dl->AddRectFilled(o, o + avail, IM_COL32(0, 0, 0, 255));
  dl->AddImage(reinterpret_cast<ImTextureID>(static_cast<std::intptr_t>(vs.frame_tex)), io,
               io + size);
  // The current phase's mesh through the projection, as a translucent silhouette.
  std::shared_ptr<const Projection> proj;
  for (const auto& src : sources_of(app, "Projection")) {
    auto ps = payloads<Projection>(tapped(app, src));
    if (!ps.empty()) proj = ps.back();
  }
  int phase = 0;
  for (const auto& src : sources_of(app, "CardiacPhase")) {
    auto ps = payloads<CardiacPhase>(tapped(app, src));
    if (!ps.empty()) phase = ps.back()->phase_index;
  }
  std::vector<std::shared_ptr<const Mesh>> meshes;
  for (const auto& src : sources_of(app, "MeshSeries")) {
    auto m = meshes_of(app, src);
    if (!m.empty()) meshes = m;
  }
  if (proj && !meshes.empty()) {
    const Mesh& m = *meshes[static_cast<std::size_t>(
        std::clamp(phase, 0, static_cast<int>(meshes.size()) - 1))];
    const float sx = size.x / static_cast<float>(f.width),
                sy = size.y / static_cast<float>(f.height);
    std::vector<ImVec2> p(m.vertices.size());
    for (std::size_t i = 0; i < p.size(); ++i) {
      const auto uv = proj->project(m.vertices[i]);
      p[i] = {io.x + static_cast<float>(uv[0] + 0.5) * sx,
              io.y + static_cast<float>(uv[1] + 0.5) * sy};
    }
    for (const auto& t : m.triangles)
      dl->AddTriangleFilled(p[t[0]], p[t[1]], p[t[2]], IM_COL32(255, 80, 60, 18));
  }
  char b[96];
  std::snprintf(b, sizeof b, "frame %llu", static_cast<unsigned long long>(f.frame_number));
  dl->AddText(io + ImVec2{8, 8}, IM_COL32(255, 255, 0, 255), b);
  ImGui::Dummy(avail);
}

void overlay_view(App& app) {
  ViewerState& vs = app.viewers();
  source_combo(app, "frames", vs.frame_src, {"XrayFrame"});
  ImGui::SameLine();
  source_combo(app, "ECG", vs.ecg_src, {"EcgSamples"});
  const LiveStatus st = live_status(app);
  ImGui::SameLine();
  ImGui::TextDisabled("%llu frames, %.1f/s | %s | %s | %s",
                      static_cast<unsigned long long>(st.frames), st.fps, st.ecg.c_str(),
                      st.phase.c_str(), st.tracking.c_str());
  ImVec2 avail = ImGui::GetContentRegionAvail();
  const float strip = std::min(90.0f, avail.y * 0.3f);
  overlay_image(app, {avail.x, std::max(20.0f, avail.y - strip - 4)});
  ecg_strip(app, {avail.x, strip});
}

}  // namespace

void draw_viewer_tabs(App& app) {
  auto sel = [&](const char* tab) {
    return app.viewers().focus_tab == tab ? ImGuiTabItemFlags_SetSelected : 0;
  };
  if (ImGui::BeginTabItem("Slice view", nullptr, sel("slice"))) {
    slice_view(app);
    ImGui::EndTabItem();
  }
  if (ImGui::BeginTabItem("Mesh view", nullptr, sel("mesh"))) {
    mesh_view(app);
    ImGui::EndTabItem();
  }
  if (ImGui::BeginTabItem("Overlay", nullptr, sel("overlay"))) {
    overlay_view(app);
    ImGui::EndTabItem();
  }
  if (ImGui::BeginTabItem("Volume curve", nullptr, sel("curve"))) {
    volume_curve(app);
    ImGui::EndTabItem();
  }
}

// [SECTION] procedure screen
// ------------------------------------------------------------------------

void draw_procedure_screen(App& app) {
  const ImVec2 ds = ImGui::GetIO().DisplaySize;
  ImGui::SetNextWindowPos({0, 0});
  ImGui::SetNextWindowSize(ds);
  ImGui::Begin("##procedure", nullptr,
               ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove |
                   ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoBringToFrontOnFocus);
  ViewerState& vs = app.viewers();
  const bool running = app.runner().running();
  ImGui::SetWindowFontScale(1.6f);
  ImGui::PushStyleColor(ImGuiCol_Button,
                        running ? IM_COL32(60, 60, 60, 255) : IM_COL32(30, 130, 60, 255));
  if (running) ImGui::BeginDisabled();
  if (ImGui::Button("START", {200, 64})) app.action_run(true, app.run_settings.duration_s);
  if (running) ImGui::EndDisabled();
  ImGui::PopStyleColor();
  ImGui::SameLine();
  ImGui::PushStyleColor(ImGuiCol_Button,
                        running ? IM_COL32(170, 40, 40, 255) : IM_COL32(60, 60, 60, 255));
  if (!running) ImGui::BeginDisabled();
  if (ImGui::Button("STOP", {200, 64})) app.action_stop();
  if (!running) ImGui::EndDisabled();
  ImGui::PopStyleColor();
  ImGui::SameLine();
  // Pick the frames and ECG outputs automatically (the graph is locked, nobody chooses here).
  auto first = [&](const char* type) {
    auto s = sources_of(app, type);
    return s.empty() ? std::string() : s.front();
  };
  if (vs.frame_src.empty()) vs.frame_src = first("XrayFrame");
  if (vs.ecg_src.empty()) vs.ecg_src = first("EcgSamples");
  const LiveStatus st = live_status(app);
  ImGui::BeginGroup();
  ImGui::Text("%s  %s", app.doc().file().filename().c_str(), running ? "RUNNING" : "stopped");
  auto lamp = [](bool ok, const std::string& text) {
    ImGui::TextColored(ok ? ImVec4{0.3f, 0.95f, 0.4f, 1} : ImVec4{1, 0.45f, 0.35f, 1}, "%s",
                       text.c_str());
  };
  lamp(st.ecg_ok, st.ecg);
  ImGui::SameLine();
  char b[64];
  std::snprintf(b, sizeof b, "  frames %llu (%.1f/s)", static_cast<unsigned long long>(st.frames),
                st.fps);
  lamp(st.fps > 0 || (st.frames > 0 && !running), b);
  ImGui::SameLine();
  lamp(st.tracking_ok, "  " + st.tracking);
  ImGui::SameLine();
  lamp(st.phase_ok, "  " + st.phase);
  ImGui::EndGroup();
  ImGui::SetWindowFontScale(1.0f);
  if (auto r = app.runner().result(); r && !running && r->status == RunStatus::Error)
    ImGui::TextColored({1, 0.42f, 0.42f, 1}, "stopped by an error in node %s: %s",
                       r->failed_node.c_str(), r->message.c_str());
  if (const std::string e = app.runner().error(); !e.empty())
    ImGui::TextColored({1, 0.42f, 0.42f, 1}, "%s", e.c_str());
  ImVec2 avail = ImGui::GetContentRegionAvail();
  const float strip = 110;
  overlay_image(app, {avail.x, std::max(40.0f, avail.y - strip - 6)});
  ecg_strip(app, {avail.x, strip});
  ImGui::End();
}

}  // namespace cathflow::editor
