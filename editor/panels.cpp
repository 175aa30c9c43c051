// cathflow/editor/panels.cpp — palette, inspector, problems and run panels.
#include "editor/panels.hpp"

#include <imgui.h>
#include <imgui_stdlib.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <set>

#include "core/graph/port_types.hpp"
#include "editor/app.hpp"
#include "editor/viewers.hpp"

namespace cathflow::editor {

ImU32 lighten_for_text(ImU32 c);

namespace {

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

ImVec4 to_vec4(ImU32 c) {
  return ImGui::ColorConvertU32ToFloat4(c);
}

std::string range_text(const ParamDecl& p) {
  std::string t;
  auto num = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return std::string(b);
  };
  if (p.min && p.max)
    t = "range " + num(*p.min) + " .. " + num(*p.max);
  else if (p.min)
    t = "at least " + num(*p.min);
  else if (p.max)
    t = "at most " + num(*p.max);
  if (!p.unit.empty()) t += (t.empty() ? "" : ", ") + std::string("unit ") + p.unit;
  return t;
}

// Inspector state that lives across frames.
struct InspectorState {
  std::map<std::string, std::string> errors;  // "node.param" -> refusal message
  int gesture = 0;
  std::string rename_buf, rename_for;
  std::string rename_error;
};
InspectorState& inspector_state() {
  static InspectorState s;
  return s;
}

void apply(App& app, const std::string& node, const ParamDecl& p, const json& value) {
  InspectorState& st = inspector_state();
  const std::string key = node + "." + p.name;
  const std::string gesture = key + "#" + std::to_string(st.gesture);
  EditResult r = app.doc().set_param(node, p.name, value, gesture);
  if (r)
    st.errors.erase(key);
  else
    st.errors[key] = r.message;
}

void param_widget(App& app, const NodeInstance& n, const ParamDecl& p) {
  InspectorState& st = inspector_state();
  const bool is_set = n.params.contains(p.name);
  const json cur = is_set ? n.params.at(p.name) : p.default_value;
  const std::string label = p.name + "##" + n.id;
  const std::string unit = p.unit.empty() ? "" : " " + p.unit;
  bool changed = false;
  json value = cur;
  ImGui::PushID(p.name.c_str());
  ImGui::SetNextItemWidth(-90);
  switch (p.type) {
    case ParamType::Bool: {
      bool v = cur.is_boolean() ? cur.get<bool>() : false;
      if (ImGui::Checkbox(p.name.c_str(), &v)) {
        value = v;
        changed = true;
      }
      break;
    }
    case ParamType::Int: {
      long long v = cur.is_number() ? cur.get<long long>() : 0;
      const bool slider = p.min && p.max && (*p.max - *p.min) <= 1e6;
      const std::string fmt = "%lld" + unit;
      if (slider) {
        long long lo = static_cast<long long>(*p.min), hi = static_cast<long long>(*p.max);
        changed = ImGui::SliderScalar(p.name.c_str(), ImGuiDataType_S64, &v, &lo, &hi, fmt.c_str());
      } else {
        changed = ImGui::InputScalar(p.name.c_str(), ImGuiDataType_S64, &v, nullptr, nullptr,
                                     fmt.c_str());
      }
      if (changed) value = v;
      break;
    }
    case ParamType::Float: {
      double v = cur.is_number() ? cur.get<double>() : 0;
      const bool slider = p.min && p.max && std::isfinite(*p.min) && std::isfinite(*p.max) &&
                          (*p.max - *p.min) <= 1e6;
      const std::string fmt = "%.4g" + unit;
      if (slider) {
        double lo = *p.min, hi = *p.max;
        changed =
            ImGui::SliderScalar(p.name.c_str(), ImGuiDataType_Double, &v, &lo, &hi, fmt.c_str());
      } else {
        changed = ImGui::InputDouble(p.name.c_str(), &v, 0, 0, fmt.c_str());
      }
      if (changed) value = v;
      break;
    }
    case ParamType::Enum: {
      const std::string s = cur.is_string() ? cur.get<std::string>() : "";
      if (ImGui::BeginCombo(p.name.c_str(), s.c_str())) {
        for (const auto& c : p.choices)
          if (ImGui::Selectable(c.c_str(), c == s)) {
            value = c;
            changed = true;
          }
        ImGui::EndCombo();
      }
      break;
    }
    case ParamType::Vec3: {
      double v[3] = {0, 0, 0};
      if (cur.is_array() && cur.size() == 3)
        for (int i = 0; i < 3; ++i)
          v[i] = cur[static_cast<std::size_t>(i)].is_number()
                     ? cur[static_cast<std::size_t>(i)].get<double>()
                     : 0;
      const std::string fmt = "%.3g" + unit;
      if (ImGui::DragScalarN(p.name.c_str(), ImGuiDataType_Double, v, 3, 0.1f, nullptr, nullptr,
                             fmt.c_str())) {
        value = json::array({v[0], v[1], v[2]});
        changed = true;
      }
      break;
    }
    case ParamType::String:
    case ParamType::Path: {
      std::string s = cur.is_string() ? cur.get<std::string>() : cur.dump();
      if (p.type == ParamType::Path) ImGui::SetNextItemWidth(-120);
      if (ImGui::InputText(p.name.c_str(), &s)) {
        value = s;
        changed = true;
      }
      if (p.type == ParamType::Path) {
        const bool activated = ImGui::IsItemActivated();
        if (activated) ++st.gesture;
        ImGui::SameLine();
        if (ImGui::SmallButton("...")) {
          std::filesystem::path start = app.doc().graph().base_dir();
          if (!s.empty())
            start = std::filesystem::path(s).is_absolute() ? std::filesystem::path(s) : start / s;
          app.browser.open("Choose " + p.name, FileBrowser::Mode::Any, start);
          app.browser.purpose = "param:" + n.id + "." + p.name;
        }
      }
      break;
    }
  }
  if (p.type != ParamType::Path && ImGui::IsItemActivated()) ++st.gesture;
  if (ImGui::IsItemHovered()) {
    ImGui::BeginTooltip();
    ImGui::PushTextWrapPos(360);
    ImGui::TextUnformatted(p.doc.c_str());
    const std::string r = range_text(p);
    if (!r.empty()) ImGui::TextDisabled("%s", r.c_str());
    ImGui::TextDisabled("default %s%s", p.default_value.dump().c_str(),
                        p.type == ParamType::Float || p.type == ParamType::Int ? "" : "");
    ImGui::PopTextWrapPos();
    ImGui::EndTooltip();
  }
  if (changed) apply(app, n.id, p, value);
  if (is_set) {
    ImGui::SameLine();
    if (ImGui::SmallButton("reset")) app.doc().reset_param(n.id, p.name);
  }
  auto err = st.errors.find(n.id + "." + p.name);
  if (err != st.errors.end()) {
    ImGui::PushTextWrapPos(0);
    ImGui::TextColored({1.0f, 0.42f, 0.42f, 1}, "%s", err->second.c_str());
    ImGui::PopTextWrapPos();
  }
  ImGui::PopID();
}

}  // namespace

void add_node_at_view_centre(App& app, const std::string& type) {
  const Point c = app.canvas().view_center();
  // Successive adds step down so they do not pile up exactly.
  static int step = 0;
  const Point p{c.x - NodeGeometry::kWidth / 2 + static_cast<float>(step % 5) * 24,
                c.y - 40 + static_cast<float>(step % 5) * 24};
  ++step;
  std::string id;
  EditResult r = app.doc().add_node(type, p, {}, &id);
  if (r)
    app.canvas().select({id});
  else
    app.set_status(r.message);
}

void draw_palette(App& app) {
  static std::string filter;
  ImGui::SetNextItemWidth(-1);
  ImGui::InputTextWithHint("##search", "search name and doc", &filter);
  const std::string f = lower(filter);
  std::map<std::string, std::vector<const NodeDecl*>> by_category;
  for (const NodeDecl* d : NodeRegistry::instance().all()) {
    if (d->category() == "editor") continue;  // the editor's own taps are not for graphs
    if (!f.empty() && lower(d->type).find(f) == std::string::npos &&
        lower(d->doc).find(f) == std::string::npos)
      continue;
    by_category[d->category()].push_back(d);
  }
  ImGui::BeginChild("palette_list");
  if (by_category.empty()) ImGui::TextDisabled("no node type matches '%s'", filter.c_str());
  const bool locked = app.doc().locked();
  for (const auto& [cat, decls] : by_category) {
    ImGui::PushStyleColor(ImGuiCol_Text, to_vec4(lighten_for_text(category_color(cat))));
    const bool open = ImGui::TreeNodeEx(cat.c_str(), ImGuiTreeNodeFlags_DefaultOpen);
    ImGui::PopStyleColor();
    if (!open) continue;
    for (const NodeDecl* d : decls) {
      const std::string name = d->type.substr(cat.size() + 1);
      ImGui::Selectable((name + "##" + d->type).c_str(), false,
                        ImGuiSelectableFlags_AllowDoubleClick);
      if (ImGui::IsItemHovered() && ImGui::IsMouseDoubleClicked(0) && !locked)
        add_node_at_view_centre(app, d->type);
      if (!locked && ImGui::BeginDragDropSource()) {
        ImGui::SetDragDropPayload("CATHFLOW_NODE_TYPE", d->type.data(), d->type.size());
        ImGui::Text("add %s", d->type.c_str());
        ImGui::EndDragDropSource();
      } else if (ImGui::IsItemHovered()) {
        ImGui::BeginTooltip();
        ImGui::PushTextWrapPos(380);
        ImGui::TextUnformatted(d->type.c_str());
        ImGui::Separator();
        ImGui::TextUnformatted(d->doc.c_str());
        ImGui::PopTextWrapPos();
        ImGui::EndTooltip();
      }
    }
    ImGui::TreePop();
  }
  ImGui::EndChild();
}

void draw_inspector(App& app) {
  Document& doc = app.doc();
  const auto& sel = app.canvas().selection();
  if (sel.size() != 1) {
    ImGui::TextDisabled(sel.empty() ? "Select a node to see and edit it." : "%zu nodes selected.",
                        sel.size());
    ImGui::TextDisabled("Graph: %zu nodes, %zu links", doc.graph().nodes().size(),
                        doc.graph().links().size());
    if (doc.graph().extra().contains("doc") && doc.graph().extra()["doc"].is_string()) {
      ImGui::Separator();
      ImGui::PushTextWrapPos(0);
      ImGui::TextUnformatted(doc.graph().extra()["doc"].get<std::string>().c_str());
      ImGui::PopTextWrapPos();
    }
    return;
  }
  const NodeInstance* n = doc.graph().find_node(*sel.begin());
  if (!n) return;
  const NodeDecl* d = NodeRegistry::instance().find(n->type);
  InspectorState& st = inspector_state();
  if (st.rename_for != n->id) {
    st.rename_for = n->id;
    st.rename_buf = n->id;
    st.rename_error.clear();
  }
  ImGui::SetNextItemWidth(-60);
  const ImGuiInputTextFlags flags = doc.locked() ? ImGuiInputTextFlags_ReadOnly : 0;
  ImGui::InputText("id", &st.rename_buf, flags);
  if (ImGui::IsItemDeactivatedAfterEdit() && st.rename_buf != n->id) {
    const std::string old = n->id;
    EditResult r = doc.rename_node(old, st.rename_buf);
    if (r) {
      app.canvas().select({st.rename_buf});
      st.rename_for = st.rename_buf;
      st.rename_error.clear();
    } else {
      st.rename_error = r.message;
      st.rename_buf = old;
    }
    return;  // the node reference may be stale now
  }
  if (!st.rename_error.empty())
    ImGui::TextColored({1, 0.42f, 0.42f, 1}, "%s", st.rename_error.c_str());
  ImGui::TextColored(to_vec4(d ? category_color(d->category()) : IM_COL32(200, 60, 60, 255)), "%s",
                     n->type.c_str());
  if (!d) {
    ImGui::TextColored({1, 0.42f, 0.42f, 1}, "unknown node type: it cannot run");
    return;
  }
  ImGui::SameLine();
  ImGui::TextDisabled("v%d %s%s", d->version,
                      d->concurrency == Concurrency::Parallel ? "parallel" : "serial",
                      d->is_source ? ", source" : "");
  ImGui::PushTextWrapPos(0);
  ImGui::TextUnformatted(d->doc.c_str());
  ImGui::PopTextWrapPos();
  const auto& run = app.run_view();
  if (auto it = run.find(n->id); it != run.end()) {
    const NodeReport& r = it->second;
    ImGui::TextColored(to_vec4(state_color(r.state)), "%s",
                       std::string(to_string(r.state)).c_str());
    ImGui::SameLine();
    ImGui::TextDisabled("%llu calls, %.1f ms total, %.1f ms max",
                        static_cast<unsigned long long>(r.calls), r.time_ms_total, r.time_ms_max);
    if (!r.message.empty()) {
      ImGui::PushTextWrapPos(0);
      ImGui::TextColored(to_vec4(state_color(r.state)), "%s", r.message.c_str());
      ImGui::PopTextWrapPos();
    }
  }
  if (!d->params.empty() && ImGui::CollapsingHeader("Parameters", ImGuiTreeNodeFlags_DefaultOpen)) {
    if (doc.locked()) ImGui::BeginDisabled();
    for (const auto& p : d->params) param_widget(app, *n, p);
    if (doc.locked()) ImGui::EndDisabled();
    // The node may have been renamed or removed by an edit above: re-find before going on.
    n = doc.graph().find_node(*sel.begin());
    if (!n) return;
  }
  auto port_rows = [](const auto& ports, bool inputs) {
    for (const auto& port : ports) {
      ImGui::TextColored(to_vec4(port_type_color(port.type)), "%s", port.name.c_str());
      ImGui::SameLine();
      ImGui::TextDisabled("%s", port.type.c_str());
      if constexpr (requires { port.policy; }) {
        if (inputs) {
          ImGui::SameLine();
          ImGui::TextDisabled("%s%s%s", std::string(to_string(port.policy)).c_str(),
                              port.optional ? ", optional" : "",
                              port.collect_set ? ", whole set" : "");
        }
      }
      ImGui::Indent();
      ImGui::PushTextWrapPos(0);
      ImGui::TextUnformatted(port.doc.c_str());
      ImGui::PopTextWrapPos();
      ImGui::Unindent();
    }
  };
  if (!d->inputs.empty() && ImGui::CollapsingHeader("Inputs", ImGuiTreeNodeFlags_DefaultOpen))
    port_rows(d->inputs, true);
  if (!d->outputs.empty() && ImGui::CollapsingHeader("Outputs", ImGuiTreeNodeFlags_DefaultOpen))
    port_rows(d->outputs, false);
  // Links of this node (unlink from here too).
  if (ImGui::CollapsingHeader("Links")) {
    const auto links = doc.graph().links();  // copy: unlinking edits the list
    for (const auto& l : links) {
      if (l.from.node != n->id && l.to.node != n->id) continue;
      ImGui::PushID((l.from.str() + ">" + l.to.str()).c_str());
      ImGui::Text("%s -> %s", l.from.str().c_str(), l.to.str().c_str());
      if (!doc.locked()) {
        ImGui::SameLine();
        if (ImGui::SmallButton("unlink")) doc.remove_link(l.from, l.to);
      }
      ImGui::PopID();
    }
  }
}

ImU32 lighten_for_text(ImU32 c) {
  ImVec4 v = ImGui::ColorConvertU32ToFloat4(c);
  v.x += (1 - v.x) * 0.45f;
  v.y += (1 - v.y) * 0.45f;
  v.z += (1 - v.z) * 0.45f;
  return ImGui::ColorConvertFloat4ToU32(v);
}

void draw_problems(App& app) {
  const auto& problems = app.problems();
  if (problems.empty()) {
    ImGui::TextColored({0.4f, 0.85f, 0.5f, 1}, "No problems: the graph is valid.");
    return;
  }
  ImGui::TextColored({1, 0.6f, 0.3f, 1}, "%zu problem%s", problems.size(),
                     problems.size() == 1 ? "" : "s");
  for (std::size_t i = 0; i < problems.size(); ++i) {
    const Problem& p = problems[i];
    const std::string text = (p.json_path.empty() ? "" : p.json_path + ": ") + p.message;
    ImGui::PushID(static_cast<int>(i));
    if (ImGui::Selectable(text.c_str(),
                          !p.node.empty() && app.canvas().selection().count(p.node))) {
      if (!p.node.empty() && app.doc().graph().find_node(p.node)) {
        app.canvas().select({p.node});
        app.canvas().center_on(app.doc(), p.node);
      }
    }
    ImGui::PopID();
  }
}

void draw_run_panel(App& app) {
  RunController& rc = app.runner();
  auto& rs = app.run_settings;
  const bool running = rc.running();
  if (running) ImGui::BeginDisabled();
  if (ImGui::Button("Run (F5)")) app.action_run(false);
  ImGui::SameLine();
  if (ImGui::Button("Run live")) app.action_run(true, rs.duration_s);
  if (running) ImGui::EndDisabled();
  ImGui::SameLine();
  if (!running) ImGui::BeginDisabled();
  if (ImGui::Button("Stop (Shift+F5)")) app.action_stop();
  if (!running) ImGui::EndDisabled();
  ImGui::SameLine();
  ImGui::SetNextItemWidth(90);
  ImGui::InputInt("threads", &rs.threads);
  rs.threads = std::clamp(rs.threads, 0, 256);
  ImGui::SameLine();
  ImGui::Checkbox("simulated clock", &rs.simulated);
  ImGui::SameLine();
  ImGui::SetNextItemWidth(90);
  ImGui::InputDouble("live duration s (0 = until stop)", &rs.duration_s, 0, 0, "%.1f");
  if (rs.duration_s < 0) rs.duration_s = 0;
  ImGui::SetNextItemWidth(-120);
  ImGui::InputText("##out", &rs.out_dir);
  ImGui::SameLine();
  if (ImGui::SmallButton("...##outdir")) {
    app.browser.open("Output folder", FileBrowser::Mode::Any, rs.out_dir);
    app.browser.purpose = "outdir";
  }
  ImGui::SameLine();
  ImGui::TextDisabled("out folder");

  if (running) {
    ImGui::TextColored({0.4f, 0.65f, 1, 1}, "running ... %.1f s", rc.elapsed_s());
  } else if (auto r = rc.result()) {
    const ImVec4 col =
        r->status == RunStatus::Ok ? ImVec4{0.4f, 0.85f, 0.5f, 1} : ImVec4{1, 0.42f, 0.42f, 1};
    ImGui::TextColored(col, "%s in %.0f ms%s%s", std::string(to_string(r->status)).c_str(),
                       r->wall_ms, r->failed_node.empty() ? "" : ": node ", r->failed_node.c_str());
    if (!r->failed_node.empty()) {
      ImGui::SameLine();
      if (ImGui::SmallButton("show") && app.doc().graph().find_node(r->failed_node)) {
        app.canvas().select({r->failed_node});
        app.canvas().center_on(app.doc(), r->failed_node);
      }
    }
    if (!r->message.empty()) {
      ImGui::PushTextWrapPos(0);
      ImGui::TextColored(col, "%s", r->message.c_str());
      ImGui::PopTextWrapPos();
    }
  }
  if (const std::string e = rc.error(); !e.empty()) {
    ImGui::PushTextWrapPos(0);
    ImGui::TextColored({1, 0.42f, 0.42f, 1}, "%s", e.c_str());
    ImGui::PopTextWrapPos();
  }
  const auto reports = rc.reports();
  if (reports.empty()) return;
  if (ImGui::BeginTable("reports", 8,
                        ImGuiTableFlags_RowBg | ImGuiTableFlags_Borders | ImGuiTableFlags_ScrollY |
                            ImGuiTableFlags_SizingStretchProp)) {
    ImGui::TableSetupScrollFreeze(0, 1);
    for (const char* h : {"node", "state", "progress", "calls", "in", "out", "ms total", "message"})
      ImGui::TableSetupColumn(h);
    ImGui::TableHeadersRow();
    std::set<std::string> taps;
    for (const auto& [port, id] : app.viewers().taps) taps.insert(id);
    for (const auto& r : reports) {
      if (taps.count(r.id)) continue;  // the viewers' taps are not part of the graph
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      if (ImGui::Selectable(r.id.c_str(), app.canvas().selection().count(r.id) > 0,
                            ImGuiSelectableFlags_SpanAllColumns) &&
          app.doc().graph().find_node(r.id))
        app.canvas().select({r.id});
      ImGui::TableNextColumn();
      ImGui::TextColored(to_vec4(state_color(r.state)), "%s",
                         std::string(to_string(r.state)).c_str());
      ImGui::TableNextColumn();
      ImGui::ProgressBar(static_cast<float>(r.state == NodeState::Done ? 1.0 : r.progress),
                         {-1, 0});
      ImGui::TableNextColumn();
      ImGui::Text("%llu", static_cast<unsigned long long>(r.calls));
      ImGui::TableNextColumn();
      ImGui::Text("%llu", static_cast<unsigned long long>(r.messages_in));
      ImGui::TableNextColumn();
      ImGui::Text("%llu", static_cast<unsigned long long>(r.messages_out));
      ImGui::TableNextColumn();
      ImGui::Text("%.1f", r.time_ms_total);
      ImGui::TableNextColumn();
      ImGui::TextUnformatted(r.message.c_str());
    }
    ImGui::EndTable();
  }
}

}  // namespace cathflow::editor
