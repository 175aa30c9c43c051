// cathflow/editor/canvas.cpp — drawing and mouse handling of the node canvas.
//
// Screen = origin + (canvas + pan) * zoom. Every frame rebuilds a small layout table (node
// rectangles and port positions in screen space) used for both drawing and hit testing, and
// skips nodes and links whose bounding boxes miss the visible area.
//
// Drawing cost: under Xvfb the editor renders with Mesa llvmpipe (software), where a frame's
// cost is the number of triangles, how many 64x64 tiles each one touches and the area shaded
// (blending on everything). So the canvas fills its background once (the host window's
// background, see kCanvasBackground), draws grid lines as 1-pixel rectangles, links with an
// integer width (ImGui's textured anti-aliased lines: 2 triangles a segment instead of 6) and
// with few segments when zoomed out, and rounded node rectangles as three rectangles and four
// small corner fans (ImGui's own rounded fill is one fan of long slivers plus a fringe).
#include "editor/canvas.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/graph/port_types.hpp"

namespace cathflow::editor {

namespace {
constexpr float kPortRadius = 5.0f;
constexpr float kMinZoom = 0.08f, kMaxZoom = 3.0f;
constexpr float kMinimapW = 200, kMinimapH = 130;

ImU32 rgb(std::uint32_t c, int alpha = 255) {
  return IM_COL32((c >> 16) & 0xFF, (c >> 8) & 0xFF, c & 0xFF, alpha);
}
ImU32 lighten(ImU32 c, float f) {
  ImVec4 v = ImGui::ColorConvertU32ToFloat4(c);
  v.x += (1 - v.x) * f;
  v.y += (1 - v.y) * f;
  v.z += (1 - v.z) * f;
  return ImGui::ColorConvertFloat4ToU32(v);
}
ImU32 with_alpha(ImU32 c, int a) {
  return (c & 0x00FFFFFFu) | (static_cast<ImU32>(a) << 24);
}
float dist2(ImVec2 a, ImVec2 b) {
  return (a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y);
}
bool overlaps(ImVec2 amin, ImVec2 amax, ImVec2 bmin, ImVec2 bmax) {
  return amin.x <= bmax.x && amax.x >= bmin.x && amin.y <= bmax.y && amax.y >= bmin.y;
}
ImVec2 bezier(ImVec2 p0, ImVec2 p1, ImVec2 p2, ImVec2 p3, float t) {
  const float u = 1 - t;
  const float a = u * u * u, b = 3 * u * u * t, c = 3 * u * t * t, d = t * t * t;
  return {a * p0.x + b * p1.x + c * p2.x + d * p3.x, a * p0.y + b * p1.y + c * p2.y + d * p3.y};
}
float link_tangent(ImVec2 a, ImVec2 b, float zoom) {
  return std::max(40.0f * zoom, std::fabs(b.x - a.x) * 0.5f);
}
// A filled rectangle with rounded top and/or bottom corners, as three axis-aligned rectangles
// and small corner fans: the shape of AddRectFilled with rounding, without its fan of long
// slivers across the whole rectangle.
void fill_round_rect(ImDrawList* dl, ImVec2 a, ImVec2 b, ImU32 col, float r, bool round_top,
                     bool round_bottom) {
  r = std::min({r, (b.x - a.x) * 0.5f, (b.y - a.y) * (round_top && round_bottom ? 0.5f : 1.0f)});
  if (r < 0.5f || (!round_top && !round_bottom)) {
    dl->AddRectFilled(a, b, col);
    return;
  }
  const float yt = round_top ? a.y + r : a.y, yb = round_bottom ? b.y - r : b.y;
  dl->AddRectFilled({a.x + r, a.y}, {b.x - r, b.y}, col);
  dl->AddRectFilled({a.x, yt}, {a.x + r, yb}, col);
  dl->AddRectFilled({b.x - r, yt}, {b.x, yb}, col);
  auto corner = [&](ImVec2 c, int a_min_of_12, int a_max_of_12) {
    dl->PathLineTo(c);
    dl->PathArcToFast(c, r, a_min_of_12, a_max_of_12);
    dl->PathFillConvex(col);
  };
  if (round_top) {
    corner({a.x + r, a.y + r}, 6, 9);
    corner({b.x - r, a.y + r}, 9, 12);
  }
  if (round_bottom) {
    corner({b.x - r, b.y - r}, 0, 3);
    corner({a.x + r, b.y - r}, 3, 6);
  }
}
// Distance of q from the line through a and b (from a when a == b).
float off_chord(ImVec2 q, ImVec2 a, ImVec2 b) {
  const float cx = b.x - a.x, cy = b.y - a.y, cl = std::sqrt(cx * cx + cy * cy);
  if (cl < 1e-3f) return std::sqrt(dist2(q, a));
  return std::fabs((q.x - a.x) * cy - (q.y - a.y) * cx) / cl;
}
std::string key_of(const PortRef& p) {
  return p.node + "." + p.port;
}
}  // namespace

ImU32 category_color(const std::string& category) {
  static const std::map<std::string, std::uint32_t> known = {
      {"core", 0x5A6B8C},    {"io", 0x2E8B8B},           {"segmentation", 0x7D5BA6},
      {"meshing", 0xC2782F}, {"registration", 0x3F8F4F}, {"devices", 0xB0484F},
      {"render", 0xB59A2A},
  };
  auto it = known.find(category);
  if (it != known.end()) return rgb(it->second);
  std::uint32_t h = 2166136261u;
  for (char c : category) h = (h ^ static_cast<unsigned char>(c)) * 16777619u;
  return rgb(0x404040 | (h & 0x7F7F7F));
}

ImU32 port_type_color(const std::string& type) {
  const PortType* t = PortTypeRegistry::instance().find(type);
  return rgb(t ? t->color_rgb : 0x909090);
}

ImU32 state_color(NodeState s) {
  switch (s) {
    case NodeState::Idle:
      return IM_COL32(120, 120, 120, 255);
    case NodeState::Running:
      return IM_COL32(60, 140, 230, 255);
    case NodeState::Done:
      return IM_COL32(60, 180, 90, 255);
    case NodeState::Warning:
      return IM_COL32(230, 160, 40, 255);
    case NodeState::Error:
      return IM_COL32(220, 60, 60, 255);
  }
  return IM_COL32(120, 120, 120, 255);
}

// --- view --------------------------------------------------------------------------------------

void Canvas::set_view(Point pan, float zoom) {
  pan_ = pan;
  zoom_ = std::clamp(zoom, kMinZoom, kMaxZoom);
}

Point Canvas::screen_to_canvas(ImVec2 s) const {
  return {(s.x - origin_.x) / zoom_ - pan_.x, (s.y - origin_.y) / zoom_ - pan_.y};
}
ImVec2 Canvas::canvas_to_screen(Point p) const {
  return {origin_.x + (p.x + pan_.x) * zoom_, origin_.y + (p.y + pan_.y) * zoom_};
}
Point Canvas::view_center() const {
  return screen_to_canvas({origin_.x + size_.x * 0.5f, origin_.y + size_.y * 0.5f});
}

void Canvas::zoom_at(float factor, ImVec2 s) {
  const Point before = screen_to_canvas(s);
  zoom_ = std::clamp(zoom_ * factor, kMinZoom, kMaxZoom);
  // Keep the canvas point under `s` where it was.
  pan_.x = (s.x - origin_.x) / zoom_ - before.x;
  pan_.y = (s.y - origin_.y) / zoom_ - before.y;
}

void Canvas::frame_all(const Document& doc) {
  if (size_.x <= 0 || size_.y <= 0) {
    want_frame_all_ = true;  // the size is known at the next draw
    return;
  }
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  for (const auto& n : doc.graph().nodes()) {
    const Point p = node_pos(n).value_or(Point{0, 0});
    const NodeDecl* d = NodeRegistry::instance().find(n.type);
    const float h = d ? NodeGeometry::height(d->inputs.size(), d->outputs.size()) : 80;
    x0 = std::min(x0, p.x);
    y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x + NodeGeometry::kWidth);
    y1 = std::max(y1, p.y + h);
  }
  if (x0 > x1) {
    set_view({0, 0}, 1);
    return;
  }
  const float margin = 40;
  const float z = std::min({(size_.x - 2 * margin) / std::max(1.0f, x1 - x0),
                            (size_.y - 2 * margin) / std::max(1.0f, y1 - y0), 1.25f});
  zoom_ = std::clamp(z, kMinZoom, kMaxZoom);
  pan_.x = size_.x / (2 * zoom_) - (x0 + x1) / 2;
  pan_.y = size_.y / (2 * zoom_) - (y0 + y1) / 2;
}

void Canvas::center_on(const Document& doc, const std::string& id) {
  const NodeInstance* n = doc.graph().find_node(id);
  if (!n) return;
  const Point p = node_pos(*n).value_or(Point{0, 0});
  pan_.x = size_.x / (2 * zoom_) - (p.x + NodeGeometry::kWidth / 2);
  pan_.y = size_.y / (2 * zoom_) - (p.y + 40);
}

// --- selection and actions ---------------------------------------------------------------------

void Canvas::select(const std::vector<std::string>& ids, bool add) {
  if (!add) selection_.clear();
  selection_.insert(ids.begin(), ids.end());
  selected_link_.reset();
}
void Canvas::select_all(const Document& doc) {
  selection_.clear();
  for (const auto& n : doc.graph().nodes()) selection_.insert(n.id);
}
void Canvas::clear_selection() {
  selection_.clear();
  selected_link_.reset();
}

EditResult Canvas::delete_selection(Document& doc) {
  if (selected_link_ && selection_.empty()) {
    EditResult r = doc.remove_link(selected_link_->first, selected_link_->second);
    if (!r) status_ = r.message;
    selected_link_.reset();
    return r;
  }
  if (selection_.empty()) return EditResult::refused("nothing selected to delete");
  EditResult r = doc.remove_nodes(selection_vector());
  if (!r)
    status_ = r.message;
  else
    selection_.clear();
  return r;
}

EditResult Canvas::duplicate_selection(Document& doc) {
  std::vector<std::string> added;
  EditResult r = doc.duplicate(selection_vector(), &added);
  if (r)
    select(added);
  else
    status_ = r.message;
  return r;
}

std::string Canvas::copy_selection(const Document& doc) const {
  return doc.copy(selection_vector());
}

EditResult Canvas::paste(Document& doc, const std::string& text) {
  // Paste so the pasted nodes' top-left lands at the view centre (or under the cursor).
  LoadResult probe = graph_from_json_text(text, "clipboard");
  float x0 = 1e30f, y0 = 1e30f;
  for (const auto& n : probe.graph.nodes()) {
    const Point p = node_pos(n).value_or(Point{0, 0});
    x0 = std::min(x0, p.x);
    y0 = std::min(y0, p.y);
  }
  Point target = view_center();
  if (ImGui::GetCurrentContext() && size_.x > 0) {
    const ImVec2 m = ImGui::GetMousePos();
    if (m.x >= origin_.x && m.y >= origin_.y && m.x < origin_.x + size_.x &&
        m.y < origin_.y + size_.y)
      target = screen_to_canvas(m);
  }
  std::vector<std::string> added;
  EditResult r =
      doc.paste(text, x0 < 1e29f ? Point{target.x - x0, target.y - y0} : Point{0, 0}, &added);
  if (r)
    select(added);
  else
    status_ = r.message;
  return r;
}

// --- layout and hit tests ----------------------------------------------------------------------

void Canvas::build_layout(const Document& doc) {
  const auto& nodes = doc.graph().nodes();
  layout_.resize(nodes.size());
  index_.clear();
  index_.reserve(nodes.size());
  const ImVec2 vmin = origin_, vmax{origin_.x + size_.x, origin_.y + size_.y};
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    NodeLayout& l = layout_[i];
    l.node = &nodes[i];
    l.decl = NodeRegistry::instance().find(nodes[i].type);
    l.pos = node_pos(nodes[i]).value_or(Point{0, 0});
    l.height = l.decl ? NodeGeometry::height(l.decl->inputs.size(), l.decl->outputs.size())
                      : NodeGeometry::height(0, 0);
    l.min = canvas_to_screen(l.pos);
    l.max = {l.min.x + NodeGeometry::kWidth * zoom_, l.min.y + l.height * zoom_};
    // A margin so ports and badges at the edge stay visible.
    const float m = 12 * zoom_;
    l.visible =
        overlaps({l.min.x - m, l.min.y - m}, {l.max.x + m, l.max.y + m + 20 * zoom_}, vmin, vmax);
    index_[nodes[i].id] = i;
  }
}

ImVec2 Canvas::input_port(const NodeLayout& l, std::size_t i) const {
  return {l.min.x, l.min.y + (NodeGeometry::kHeader + NodeGeometry::kTypeRow +
                              NodeGeometry::kRow * (static_cast<float>(i) + 0.5f)) *
                                 zoom_};
}
ImVec2 Canvas::output_port(const NodeLayout& l, std::size_t i) const {
  ImVec2 p = input_port(l, i);
  p.x = l.max.x;
  return p;
}

int Canvas::node_at(ImVec2 s) const {
  for (int i = static_cast<int>(layout_.size()) - 1; i >= 0; --i) {  // topmost first
    const auto& l = layout_[static_cast<std::size_t>(i)];
    if (l.visible && s.x >= l.min.x && s.x <= l.max.x && s.y >= l.min.y && s.y <= l.max.y) return i;
  }
  return -1;
}

std::optional<std::pair<PortRef, bool>> Canvas::port_at(ImVec2 s) const {
  const float r = std::max(8.0f, kPortRadius * zoom_ * 1.8f);
  const float r2 = r * r;
  for (const auto& l : layout_) {
    if (!l.visible || !l.decl) continue;
    if (s.x < l.min.x - r || s.x > l.max.x + r || s.y < l.min.y - r || s.y > l.max.y + r) continue;
    for (std::size_t i = 0; i < l.decl->inputs.size(); ++i)
      if (dist2(s, input_port(l, i)) <= r2)
        return std::make_pair(PortRef{l.node->id, l.decl->inputs[i].name}, false);
    for (std::size_t i = 0; i < l.decl->outputs.size(); ++i)
      if (dist2(s, output_port(l, i)) <= r2)
        return std::make_pair(PortRef{l.node->id, l.decl->outputs[i].name}, true);
  }
  return std::nullopt;
}

std::optional<std::pair<PortRef, PortRef>> Canvas::link_at(const Document& doc, ImVec2 s) const {
  const float tol2 = 6.0f * 6.0f;
  for (const auto& link : doc.graph().links()) {
    auto a = index_.find(link.from.node), b = index_.find(link.to.node);
    if (a == index_.end() || b == index_.end()) continue;
    const auto& la = layout_[a->second];
    const auto& lb = layout_[b->second];
    if (!la.decl || !lb.decl) continue;
    const int oi = la.decl->output_index(link.from.port), ii = lb.decl->input_index(link.to.port);
    if (oi < 0 || ii < 0) continue;
    const ImVec2 p0 = output_port(la, static_cast<std::size_t>(oi));
    const ImVec2 p3 = input_port(lb, static_cast<std::size_t>(ii));
    const float t = link_tangent(p0, p3, zoom_);
    const ImVec2 p1{p0.x + t, p0.y}, p2{p3.x - t, p3.y};
    ImVec2 prev = p0;
    for (int k = 1; k <= 24; ++k) {
      const ImVec2 q = bezier(p0, p1, p2, p3, static_cast<float>(k) / 24);
      // Distance from s to segment prev-q.
      const ImVec2 d{q.x - prev.x, q.y - prev.y};
      const float len2 = d.x * d.x + d.y * d.y;
      float u = len2 > 0 ? ((s.x - prev.x) * d.x + (s.y - prev.y) * d.y) / len2 : 0;
      u = std::clamp(u, 0.0f, 1.0f);
      if (dist2(s, {prev.x + u * d.x, prev.y + u * d.y}) <= tol2)
        return std::make_pair(link.from, link.to);
      prev = q;
    }
  }
  return std::nullopt;
}

const ConnectCheck& Canvas::check_for(const Document& doc, const PortRef& other) {
  if (drag_revision_ != doc.revision()) {
    drag_checks_.clear();
    drag_revision_ = doc.revision();
  }
  const std::string k = key_of(other);
  auto it = drag_checks_.find(k);
  if (it != drag_checks_.end()) return it->second;
  ConnectCheck c = drag_from_output_ ? doc.graph().can_connect(drag_anchor_, other)
                                     : doc.graph().can_connect(other, drag_anchor_);
  return drag_checks_.emplace(k, std::move(c)).first->second;
}

// --- drawing -----------------------------------------------------------------------------------

void Canvas::draw_grid(ImDrawList* dl) {
  const ImU32 minor = IM_COL32(60, 60, 66, 255), major = IM_COL32(78, 78, 86, 255);
  float step = 32 * zoom_;
  int every = 5;
  while (step < 12) {  // coarser grid when zoomed out, so it never turns into a grey wash
    step *= 5;
  }
  const float ox = std::fmod((pan_.x * zoom_), step * every);
  const float oy = std::fmod((pan_.y * zoom_), step * every);
  // 1-pixel rectangles on whole pixels: crisp, and 2 triangles a line with no fringe.
  int k = 0;
  for (float x = ox - step * every; x < size_.x; x += step, ++k)
    if (x >= 0) {
      const float px = std::floor(origin_.x + x);
      dl->AddRectFilled({px, origin_.y}, {px + 1, origin_.y + size_.y},
                        (k % every) == 0 ? major : minor);
    }
  k = 0;
  for (float y = oy - step * every; y < size_.y; y += step, ++k)
    if (y >= 0) {
      const float py = std::floor(origin_.y + y);
      dl->AddRectFilled({origin_.x, py}, {origin_.x + size_.x, py + 1},
                        (k % every) == 0 ? major : minor);
    }
}

void Canvas::draw_links(ImDrawList* dl, const Document& doc) {
  const ImVec2 vmin = origin_, vmax{origin_.x + size_.x, origin_.y + size_.y};
  // A whole number of pixels, so ImGui draws the anti-aliased line from its baked texture (2
  // triangles a segment; a fractional width takes 6).
  const float thick = std::max(1.0f, std::round(2.5f * zoom_));
  const float thick_sel = std::round(thick * 1.8f);
  const bool far = zoom_ < 0.35f;
  // Fewer segments when zoomed out: nobody sees the difference and it halves the vertices.
  const int segments = zoom_ < 0.5f ? 8 : (zoom_ < 1.0f ? 16 : 24);
  // Far out, anti-aliasing fringes are sub-pixel: skip them (a third of the vertices).
  const ImDrawListFlags saved_flags = dl->Flags;
  if (zoom_ < 0.35f) dl->Flags &= ~ImDrawListFlags_AntiAliasedLines;
  for (const auto& link : doc.graph().links()) {
    auto a = index_.find(link.from.node), b = index_.find(link.to.node);
    if (a == index_.end() || b == index_.end()) continue;
    const auto& la = layout_[a->second];
    const auto& lb = layout_[b->second];
    if (!la.decl || !lb.decl) continue;
    const int oi = la.decl->output_index(link.from.port), ii = lb.decl->input_index(link.to.port);
    if (oi < 0 || ii < 0) continue;
    const ImVec2 p0 = output_port(la, static_cast<std::size_t>(oi));
    const ImVec2 p3 = input_port(lb, static_cast<std::size_t>(ii));
    const float t = link_tangent(p0, p3, zoom_);
    const ImVec2 p1{p0.x + t, p0.y}, p2{p3.x - t, p3.y};
    const ImVec2 bmin{std::min({p0.x, p1.x, p2.x, p3.x}), std::min({p0.y, p3.y})};
    const ImVec2 bmax{std::max({p0.x, p1.x, p2.x, p3.x}), std::max({p0.y, p3.y})};
    if (!overlaps(bmin, bmax, vmin, vmax)) continue;
    const bool sel =
        selected_link_ && selected_link_->first == link.from && selected_link_->second == link.to;
    ImU32 col = port_type_color(la.decl->outputs[static_cast<std::size_t>(oi)].type);
    if (sel) col = IM_COL32(255, 230, 120, 255);
    int n = segments;
    if (far) {
      // Far out most links are nearly straight 1-pixel lines. The curve is symmetric about its
      // midpoint (which lies on the chord), so 2 segments draw the chord: draw it as 1, and up
      // to 8 for a link whose S bends visibly (a long link back over several columns).
      const float bend = std::max(off_chord(p1, p0, p3), off_chord(p2, p0, p3));
      n = bend < 24 ? 1 : std::min(8, 1 + static_cast<int>(bend / 12));
    }
    dl->AddBezierCubic(p0, p1, p2, p3, col, sel ? thick_sel : thick, n);
    ++drawn_links_;
  }
  dl->Flags = saved_flags;
}

void Canvas::draw_nodes(ImDrawList* dl, const Document& doc, const RunView& run) {
  ImFont* font = ImGui::GetFont();
  const float fs = ImGui::GetFontSize() * zoom_;
  const bool text = fs >= 6.0f;  // below this, text is unreadable: skip it (and its cost)
  const bool dragging_link = mode_ == Mode::LinkDrag || forced_target_.has_value();
  // Level of detail: far out, a node is a few flat rectangles (no rounding, no port discs
  // unless a link is being dragged), which keeps hundreds of nodes cheap to rasterise.
  const bool far = zoom_ < 0.35f;
  const float rounding = far ? 0 : 5 * zoom_;
  for (const auto& l : layout_) {
    if (!l.visible) continue;
    ++drawn_nodes_;
    const bool sel = selection_.count(l.node->id) > 0;
    const std::string category = l.decl ? l.decl->category() : "?";
    const ImU32 cat = l.decl ? category_color(category) : IM_COL32(150, 40, 40, 255);
    if (far && !dragging_link) {
      const ImVec2 hmax{l.max.x, l.min.y + NodeGeometry::kHeader * zoom_};
      dl->AddRectFilled(l.min, hmax, cat);  // opaque: the body starts below it
      dl->AddRectFilled({l.min.x, hmax.y}, l.max, IM_COL32(38, 40, 46, 240));
      if (sel) dl->AddRect(l.min, l.max, IM_COL32(255, 220, 90, 255), 0, 0, 2.0f);
      const auto rit = run.find(l.node->id);
      if (rit != run.end() && rit->second.state != NodeState::Idle) {
        const float b = std::max(2.0f, 8 * zoom_);
        const ImVec2 bmin{l.min.x + 4 * zoom_, l.max.y - 4 * zoom_ - b};
        dl->AddRectFilled(bmin, {bmin.x + b, bmin.y + b}, state_color(rit->second.state));
      }
      continue;
    }
    // Header (top corners rounded) and the body below it: each pixel filled once.
    const ImVec2 hmax{l.max.x, l.min.y + NodeGeometry::kHeader * zoom_};
    fill_round_rect(dl, l.min, hmax, cat, rounding, true, false);
    fill_round_rect(dl, {l.min.x, hmax.y}, l.max, IM_COL32(38, 40, 46, 240), rounding, false, true);
    dl->AddRect(l.min, l.max, sel ? IM_COL32(255, 220, 90, 255) : IM_COL32(20, 20, 24, 255),
                rounding, 0, sel ? 2.5f : 1.0f);
    const auto rit = run.find(l.node->id);
    const NodeReport* rep = rit == run.end() ? nullptr : &rit->second;
    if (text) {
      const float pad = 6 * zoom_;
      const ImVec4 clip{l.min.x + pad, l.min.y, l.max.x - pad, l.max.y};
      dl->AddText(font, fs, {l.min.x + pad, l.min.y + 4 * zoom_}, IM_COL32(255, 255, 255, 255),
                  l.node->id.c_str(), nullptr, 0, &clip);
      const std::string type_line = l.decl ? l.node->type : l.node->type + " (unknown type)";
      dl->AddText(font, fs * 0.85f, {l.min.x + pad, l.min.y + (NodeGeometry::kHeader + 2) * zoom_},
                  l.decl ? IM_COL32(170, 175, 185, 255) : IM_COL32(255, 110, 110, 255),
                  type_line.c_str(), nullptr, 0, &clip);
    }
    // Ports.
    if (l.decl) {
      const float pr = std::max(2.0f, kPortRadius * zoom_);
      auto draw_port = [&](ImVec2 p, const std::string& name, const std::string& type,
                           bool is_output) {
        ImU32 col = port_type_color(type);
        if (dragging_link && !(drag_anchor_.node == l.node->id && drag_anchor_.port == name)) {
          if (is_output != drag_from_output_) {
            const ConnectCheck& c = check_for(doc, PortRef{l.node->id, name});
            if (c.ok) {
              dl->AddCircle(p, pr + 4 * zoom_, IM_COL32(255, 255, 255, 230), 0, 2.0f);
              col = lighten(col, 0.35f);
            } else {
              col = with_alpha(col, 70);
            }
          } else {
            col = with_alpha(col, 70);
          }
        }
        dl->AddCircleFilled(p, pr, col, far ? 6 : 0);
        if (text) {
          const ImVec2 ts = font->CalcTextSizeA(fs * 0.85f, 1e9f, 0, name.c_str());
          const ImVec2 tp = is_output ? ImVec2{p.x - pr - 4 * zoom_ - ts.x, p.y - ts.y / 2}
                                      : ImVec2{p.x + pr + 4 * zoom_, p.y - ts.y / 2};
          dl->AddText(font, fs * 0.85f, tp, IM_COL32(215, 215, 220, 255), name.c_str());
        }
      };
      for (std::size_t i = 0; i < l.decl->inputs.size(); ++i)
        draw_port(input_port(l, i), l.decl->inputs[i].name, l.decl->inputs[i].type, false);
      for (std::size_t i = 0; i < l.decl->outputs.size(); ++i)
        draw_port(output_port(l, i), l.decl->outputs[i].name, l.decl->outputs[i].type, true);
    }
    // State badge and last run time, in the footer.
    const NodeState st = rep ? rep->state : NodeState::Idle;
    const float fy = l.max.y - NodeGeometry::kFooter * zoom_ * 0.5f;
    const ImVec2 badge{l.min.x + 10 * zoom_, fy};
    dl->AddCircleFilled(badge, std::max(2.0f, 5 * zoom_), state_color(st), far ? 6 : 0);
    if (rep && st == NodeState::Running && rep->progress > 0) {
      const ImVec2 bmin{l.min.x + 4 * zoom_, l.max.y - 4 * zoom_};
      dl->AddRectFilled(bmin,
                        {bmin.x + (l.max.x - l.min.x - 8 * zoom_) *
                                      static_cast<float>(std::clamp(rep->progress, 0.0, 1.0)),
                         l.max.y - 2 * zoom_},
                        state_color(st));
    }
    if (text) {
      char buf[96];
      if (rep && rep->calls > 0)
        std::snprintf(buf, sizeof buf, "%s  %.1f ms  x%llu", std::string(to_string(st)).c_str(),
                      rep->time_ms_total, static_cast<unsigned long long>(rep->calls));
      else
        std::snprintf(buf, sizeof buf, "%s", std::string(to_string(st)).c_str());
      dl->AddText(font, fs * 0.85f, {badge.x + 9 * zoom_, fy - fs * 0.85f / 2},
                  IM_COL32(190, 190, 195, 255), buf);
      if (rep && (st == NodeState::Error || st == NodeState::Warning) && !rep->message.empty()) {
        // The failure sits on the node that failed (full text in the inspector / tooltip).
        const ImVec4 clip{l.min.x - 200, l.max.y, l.max.x + 200, l.max.y + 40 * zoom_};
        dl->AddText(font, fs * 0.85f, {l.min.x, l.max.y + 3 * zoom_}, state_color(st),
                    rep->message.c_str(), nullptr, (NodeGeometry::kWidth + 160) * zoom_, &clip);
      }
    }
  }
}

void Canvas::draw_drag(ImDrawList* dl, const Document& doc) {
  const bool scripted = forced_target_.has_value();
  if (mode_ != Mode::LinkDrag && !scripted) return;
  auto a = index_.find(drag_anchor_.node);
  if (a == index_.end()) return;
  const auto& la = layout_[a->second];
  if (!la.decl) return;
  const int idx = drag_from_output_ ? la.decl->output_index(drag_anchor_.port)
                                    : la.decl->input_index(drag_anchor_.port);
  if (idx < 0) return;
  const ImVec2 anchor = drag_from_output_ ? output_port(la, static_cast<std::size_t>(idx))
                                          : input_port(la, static_cast<std::size_t>(idx));
  const ImVec2 cursor = forced_cursor_ ? *forced_cursor_ : ImGui::GetMousePos();
  const ImVec2 p0 = drag_from_output_ ? anchor : cursor;
  const ImVec2 p3 = drag_from_output_ ? cursor : anchor;
  const float t = link_tangent(p0, p3, zoom_);
  std::optional<PortRef> target = forced_target_;
  if (!scripted) {
    auto hit = port_at(cursor);
    if (hit && hit->second != drag_from_output_) target = hit->first;
  }
  ImU32 col = IM_COL32(230, 230, 230, 255);
  std::string reason;
  if (target) {
    const ConnectCheck& c = check_for(doc, *target);
    col = c.ok ? IM_COL32(120, 230, 140, 255) : IM_COL32(240, 90, 90, 255);
    if (!c.ok) reason = c.reason;
  }
  dl->AddBezierCubic(p0, {p0.x + t, p0.y}, {p3.x - t, p3.y}, p3, col, std::max(1.5f, 2.5f * zoom_));
  if (!reason.empty()) {
    // Core's reason, at the cursor.
    ImFont* font = ImGui::GetFont();
    const float fs = ImGui::GetFontSize();
    const float wrap = 380;
    const ImVec2 ts = font->CalcTextSizeA(fs, 1e9f, wrap, reason.c_str());
    const ImVec2 tp{cursor.x + 16, cursor.y + 14};
    dl->AddRectFilled({tp.x - 6, tp.y - 4}, {tp.x + ts.x + 6, tp.y + ts.y + 4},
                      IM_COL32(70, 20, 20, 235), 4);
    dl->AddRect({tp.x - 6, tp.y - 4}, {tp.x + ts.x + 6, tp.y + ts.y + 4},
                IM_COL32(240, 90, 90, 255), 4);
    dl->AddText(font, fs, tp, IM_COL32(255, 225, 225, 255), reason.c_str(), nullptr, wrap);
  }
}

bool Canvas::draw_minimap(ImDrawList* dl, const Document& doc, bool interactive) {
  if (layout_.empty()) return false;
  const ImVec2 mmax{origin_.x + size_.x - 10, origin_.y + size_.y - 10};
  const ImVec2 mmin{mmax.x - kMinimapW, mmax.y - kMinimapH};
  if (mmin.x < origin_.x || mmin.y < origin_.y) return false;
  // Bounds of the graph and of the view, in canvas units.
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  for (const auto& l : layout_) {
    x0 = std::min(x0, l.pos.x);
    y0 = std::min(y0, l.pos.y);
    x1 = std::max(x1, l.pos.x + NodeGeometry::kWidth);
    y1 = std::max(y1, l.pos.y + l.height);
  }
  const Point v0 = screen_to_canvas(origin_);
  const Point v1 = screen_to_canvas({origin_.x + size_.x, origin_.y + size_.y});
  x0 = std::min(x0, v0.x);
  y0 = std::min(y0, v0.y);
  x1 = std::max(x1, v1.x);
  y1 = std::max(y1, v1.y);
  const float s = std::min((kMinimapW - 8) / std::max(1.0f, x1 - x0),
                           (kMinimapH - 8) / std::max(1.0f, y1 - y0));
  auto to_map = [&](Point p) {
    return ImVec2{mmin.x + 4 + (p.x - x0) * s, mmin.y + 4 + (p.y - y0) * s};
  };
  dl->AddRectFilled(mmin, mmax, IM_COL32(20, 20, 24, 210), 4);
  for (const auto& l : layout_) {
    const ImVec2 a = to_map(l.pos);
    const ImVec2 b = to_map({l.pos.x + NodeGeometry::kWidth, l.pos.y + l.height});
    const bool sel = selection_.count(l.node->id) > 0;
    dl->AddRectFilled(
        a, {std::max(b.x, a.x + 1), std::max(b.y, a.y + 1)},
        sel ? IM_COL32(255, 220, 90, 255)
            : (l.decl ? category_color(l.decl->category()) : IM_COL32(150, 40, 40, 255)));
  }
  dl->AddRect(to_map(v0), to_map(v1), IM_COL32(255, 255, 255, 200), 0, 0, 1.5f);
  dl->AddRect(mmin, mmax, IM_COL32(90, 90, 100, 255), 4);
  // Click or drag in the minimap: centre the view there.
  const ImVec2 m = ImGui::GetMousePos();
  const bool inside = m.x >= mmin.x && m.x <= mmax.x && m.y >= mmin.y && m.y <= mmax.y;
  if (interactive && ((inside && ImGui::IsMouseClicked(0) && mode_ == Mode::None) ||
                      (mode_ == Mode::Minimap && ImGui::IsMouseDown(0)))) {
    mode_ = Mode::Minimap;
    const Point c{(m.x - mmin.x - 4) / s + x0, (m.y - mmin.y - 4) / s + y0};
    pan_.x = size_.x / (2 * zoom_) - c.x;
    pan_.y = size_.y / (2 * zoom_) - c.y;
    return true;
  }
  if (mode_ == Mode::Minimap && !ImGui::IsMouseDown(0)) mode_ = Mode::None;
  return inside;
}

// --- input -------------------------------------------------------------------------------------

EditResult Canvas::finish_link_drag(Document& doc, const std::optional<PortRef>& target) {
  mode_ = Mode::None;
  if (!target) return EditResult::refused("the link was dropped on no port");
  const PortRef from = drag_from_output_ ? drag_anchor_ : *target;
  const PortRef to = drag_from_output_ ? *target : drag_anchor_;
  EditResult r = doc.add_link(from, to);
  status_ = r ? "linked " + from.str() + " -> " + to.str()
              : "link " + from.str() + " -> " + to.str() + " refused: " + r.message;
  return r;
}

EditResult Canvas::link_by_drag(Document& doc, const PortRef& from, const PortRef& to) {
  drag_anchor_ = from;
  drag_from_output_ = true;
  drag_checks_.clear();
  return finish_link_drag(doc, to);
}

void Canvas::preview_link_drag(const PortRef& from, const PortRef& to) {
  drag_anchor_ = from;
  drag_from_output_ = true;
  drag_checks_.clear();
  forced_target_ = to;
  forced_cursor_.reset();
}

EditResult Canvas::release_preview(Document& doc) {
  if (!forced_target_) return EditResult::refused("no link drag in progress");
  const PortRef to = *forced_target_;
  forced_target_.reset();
  forced_cursor_.reset();
  return finish_link_drag(doc, to);
}

void Canvas::handle_input(Document& doc, bool hovered) {
  ImGuiIO& io = ImGui::GetIO();
  const ImVec2 m = io.MousePos;
  const bool editable = !doc.locked();

  // Zoom about the cursor; pan with the middle or right button (or space + left).
  if (hovered && io.MouseWheel != 0) zoom_at(std::pow(1.15f, io.MouseWheel), m);
  if (hovered && mode_ == Mode::None &&
      (ImGui::IsMouseClicked(2) || ImGui::IsMouseClicked(1) ||
       (ImGui::IsMouseClicked(0) && ImGui::IsKeyDown(ImGui::GetKeyIndex(ImGuiKey_Space))))) {
    mode_ = Mode::Pan;
    press_pos_ = m;
    moved_ = false;
  }
  if (mode_ == Mode::Pan) {
    if (io.MouseDelta.x != 0 || io.MouseDelta.y != 0) {
      pan_.x += io.MouseDelta.x / zoom_;
      pan_.y += io.MouseDelta.y / zoom_;
      if (dist2(m, press_pos_) > 9) moved_ = true;
    }
    if (!ImGui::IsMouseDown(0) && !ImGui::IsMouseDown(1) && !ImGui::IsMouseDown(2)) {
      mode_ = Mode::None;
      if (!moved_ && ImGui::IsMouseReleased(1)) {  // a right click, not a drag: context menu
        const int n = node_at(m);
        context_node_ = n >= 0 ? layout_[static_cast<std::size_t>(n)].node->id : "";
        if (!context_node_.empty() && !selection_.count(context_node_)) select({context_node_});
        ImGui::OpenPopup("canvas_context");
      }
    }
    return;
  }

  if (hovered && mode_ == Mode::None && ImGui::IsMouseClicked(0)) {
    press_pos_ = m;
    moved_ = false;
    if (auto port = port_at(m); port && editable) {
      // From an output: a new link. From a linked input: pick its link up (re-route it).
      drag_checks_.clear();
      if (port->second) {
        drag_anchor_ = port->first;
        drag_from_output_ = true;
      } else {
        const auto& links = doc.graph().links();
        auto it = std::find_if(links.begin(), links.end(),
                               [&](const Link& l) { return l.to == port->first; });
        if (it != links.end()) {
          drag_anchor_ = it->from;
          drag_from_output_ = true;
          doc.remove_link(it->from, it->to);
        } else {
          drag_anchor_ = port->first;
          drag_from_output_ = false;
        }
      }
      mode_ = Mode::LinkDrag;
    } else if (int n = node_at(m); n >= 0) {
      const std::string& id = layout_[static_cast<std::size_t>(n)].node->id;
      if (io.KeyCtrl || io.KeyShift) {
        if (selection_.count(id))
          selection_.erase(id);
        else
          selection_.insert(id);
      } else if (!selection_.count(id)) {
        select({id});
      }
      selected_link_.reset();
      if (editable) {
        mode_ = Mode::MoveNodes;
        move_start_.clear();
        for (const auto& sid : selection_)
          if (const NodeInstance* ni = doc.graph().find_node(sid))
            move_start_.push_back({sid, node_pos(*ni).value_or(Point{0, 0})});
        doc.begin_direct_edit();
      }
    } else if (auto link = link_at(doc, m)) {
      selection_.clear();
      selected_link_ = link;
    } else {
      if (!io.KeyCtrl && !io.KeyShift) clear_selection();
      mode_ = Mode::BoxSelect;
    }
  }

  switch (mode_) {
    case Mode::MoveNodes:
      if (ImGui::IsMouseDown(0)) {
        const float dx = (m.x - press_pos_.x) / zoom_, dy = (m.y - press_pos_.y) / zoom_;
        if (dx * dx + dy * dy > 0.25f) moved_ = true;
        if (moved_)
          for (const auto& [id, p0] : move_start_)
            if (NodeInstance* ni = doc.mutable_graph().find_node(id))
              set_node_pos(*ni, {p0.x + dx, p0.y + dy});
      } else {
        mode_ = Mode::None;
        doc.end_direct_edit(move_start_.size() == 1 ? "move " + move_start_[0].first
                                                    : "move nodes");
      }
      break;
    case Mode::LinkDrag:
      if (!ImGui::IsMouseDown(0)) {
        auto hit = port_at(m);
        std::optional<PortRef> target;
        if (hit && hit->second != drag_from_output_) target = hit->first;
        if (target)
          finish_link_drag(doc, target);
        else
          mode_ = Mode::None;
      }
      break;
    case Mode::BoxSelect: {
      ImDrawList* dl = ImGui::GetWindowDrawList();
      const ImVec2 a{std::min(m.x, press_pos_.x), std::min(m.y, press_pos_.y)};
      const ImVec2 b{std::max(m.x, press_pos_.x), std::max(m.y, press_pos_.y)};
      dl->AddRectFilled(a, b, IM_COL32(90, 140, 230, 50));
      dl->AddRect(a, b, IM_COL32(90, 140, 230, 200));
      if (!ImGui::IsMouseDown(0)) {
        mode_ = Mode::None;
        for (const auto& l : layout_)
          if (l.visible && overlaps(l.min, l.max, a, b)) selection_.insert(l.node->id);
      }
      break;
    }
    default:
      break;
  }
}

void Canvas::context_menu(Document& doc) {
  if (!ImGui::BeginPopup("canvas_context")) return;
  const bool editable = !doc.locked();
  if (!context_node_.empty()) {
    ImGui::TextDisabled("%s", context_node_.c_str());
    ImGui::Separator();
    if (ImGui::MenuItem("Duplicate", "Ctrl+D", false, editable)) duplicate_selection(doc);
    if (ImGui::MenuItem("Copy", "Ctrl+C")) ImGui::SetClipboardText(copy_selection(doc).c_str());
    if (ImGui::MenuItem("Delete", "Del", false, editable)) delete_selection(doc);
  } else {
    if (ImGui::MenuItem("Paste", "Ctrl+V", false, editable)) {
      const char* t = ImGui::GetClipboardText();
      if (t) paste(doc, t);
    }
    if (ImGui::MenuItem("Frame all", "F")) frame_all(doc);
    if (ImGui::MenuItem("Auto layout", "L", false, editable)) {
      doc.auto_layout(false);
      frame_all(doc);
    }
  }
  ImGui::EndPopup();
}

void Canvas::draw(Document& doc, const RunView& run, bool interactive) {
  origin_ = ImGui::GetCursorScreenPos();
  size_ = ImGui::GetContentRegionAvail();
  if (size_.x < 50) size_.x = 50;
  if (size_.y < 50) size_.y = 50;
  if (want_frame_all_) {
    want_frame_all_ = false;
    frame_all(doc);
  }
  drawn_nodes_ = drawn_links_ = 0;
  // Selection may name nodes an undo removed.
  for (auto it = selection_.begin(); it != selection_.end();)
    it = doc.graph().find_node(*it) ? std::next(it) : selection_.erase(it);

  ImGui::InvisibleButton("canvas", size_,
                         ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight |
                             ImGuiButtonFlags_MouseButtonMiddle);
  const bool hovered = ImGui::IsItemHovered();
  // Palette drag and drop: add the dropped node type where it was dropped.
  if (interactive && ImGui::BeginDragDropTarget()) {
    if (const ImGuiPayload* p = ImGui::AcceptDragDropPayload("CATHFLOW_NODE_TYPE")) {
      std::string type(static_cast<const char*>(p->Data), static_cast<std::size_t>(p->DataSize));
      std::string id;
      EditResult r = doc.add_node(type, screen_to_canvas(ImGui::GetMousePos()), {}, &id);
      if (r)
        select({id});
      else
        status_ = r.message;
    }
    ImGui::EndDragDropTarget();
  }

  ImDrawList* dl = ImGui::GetWindowDrawList();
  dl->PushClipRect(origin_, {origin_.x + size_.x, origin_.y + size_.y}, true);
  // The background is the host window's (kCanvasBackground): filling it again here would
  // shade the whole canvas twice a frame.
  draw_grid(dl);
  build_layout(doc);
  if (forced_target_) {
    // A scripted drag: put the cursor on the target port.
    auto it = index_.find(forced_target_->node);
    if (it != index_.end() && layout_[it->second].decl) {
      const int ii = layout_[it->second].decl->input_index(forced_target_->port);
      if (ii >= 0) forced_cursor_ = input_port(layout_[it->second], static_cast<std::size_t>(ii));
    }
  }
  bool over_minimap = false;
  if (interactive) {
    const ImVec2 m = ImGui::GetMousePos();
    over_minimap = mode_ == Mode::Minimap ||
                   (m.x >= origin_.x + size_.x - 10 - kMinimapW &&
                    m.y >= origin_.y + size_.y - 10 - kMinimapH && m.x <= origin_.x + size_.x &&
                    m.y <= origin_.y + size_.y && !layout_.empty() && mode_ == Mode::None);
    if (!over_minimap) handle_input(doc, hovered);
    if (mode_ == Mode::MoveNodes) build_layout(doc);  // positions changed this frame
  }
  draw_links(dl, doc);
  draw_nodes(dl, doc, run);
  draw_drag(dl, doc);
  draw_minimap(dl, doc, interactive && hovered && over_minimap);
  dl->PopClipRect();
  // Tooltip with the full state message of the hovered node.
  if (hovered && mode_ == Mode::None) {
    const int n = node_at(ImGui::GetMousePos());
    if (n >= 0) {
      const auto it = run.find(layout_[static_cast<std::size_t>(n)].node->id);
      if (it != run.end() && !it->second.message.empty()) {
        ImGui::BeginTooltip();
        ImGui::PushTextWrapPos(420);
        ImGui::TextUnformatted(it->second.message.c_str());
        ImGui::PopTextWrapPos();
        ImGui::EndTooltip();
      }
    }
  }
  if (interactive) context_menu(doc);
}

}  // namespace cathflow::editor
