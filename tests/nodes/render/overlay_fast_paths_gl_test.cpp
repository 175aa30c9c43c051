// The overlay renderer's fast paths leave the picture as it was: the mesh topology check behind
// back-face culling (closed and consistently oriented, which way), the distinct-edge lists behind
// the wireframe, and images drawn with culling equal to those drawn without it, for both
// windings of the mesh and for a mirrored projection (the other window-space handedness).
#include <catch2/catch.hpp>

#include "nodes/render/gl.hpp"
#include "nodes/render/overlay.hpp"
#include "render_support.hpp"

using namespace cathflow;
using namespace cathflow::render;

namespace {

struct Gl {
  OffscreenContext ctx;
  std::unique_ptr<OffscreenContext::Current> cur = std::make_unique<OffscreenContext::Current>(ctx);
  ~Gl() { cur.reset(); }
};

Mesh reversed(Mesh m) {
  for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

// The same surface, but with a degenerate triangle added: nothing more is drawn, and the mesh no
// longer counts as closed, so nothing is culled.
Mesh uncullable(Mesh m) {
  m.triangles.push_back({0, 0, 1});
  return m;
}

std::shared_ptr<const MeshSeries> series_of(const Mesh& m) {
  auto s = std::make_shared<MeshSeries>();
  s->phases.push_back(std::make_shared<const Mesh>(m));
  return s;
}

// The projection seen in a mirror: u -> W - 1 - u (window-space winding flips).
Projection mirrored(Projection p) {
  for (int c = 0; c < 4; ++c) p.P[c] = (p.width - 1) * p.P[8 + c] - p.P[c];
  return p;
}

std::shared_ptr<const XrayFrame> grey(int w, int h) {
  auto f = std::make_shared<XrayFrame>();
  f->width = w;
  f->height = h;
  f->bits = 16;
  f->pixels.assign(static_cast<std::size_t>(w) * h, 30000);
  return f;
}

int differing(const Image2D& a, const Image2D& b) {
  REQUIRE(a.pixels.size() == b.pixels.size());
  int n = 0;
  for (std::size_t i = 0; i < a.pixels.size(); i += 3)
    n += a.pixels[i] != b.pixels[i] || a.pixels[i + 1] != b.pixels[i + 1] ||
         a.pixels[i + 2] != b.pixels[i + 2];
  return n;
}

}  // namespace

TEST_CASE("render: MeshBuffers knows closed, consistently oriented meshes and their edges") {
  Gl gl;
  const Mesh m = test::ellipsoid({0, 0, 0}, {30, 20, 25}, 24, 12);
  MeshBuffers b;
  b.upload(m);
  const int outward = b.closed_orientation(0);
  CHECK(outward == 1);  // core's convention: counter-clockwise seen from outside
  REQUIRE(b.edge_groups(0).size() == 1);
  CHECK(b.edge_groups(0)[0].shared_by == 2);
  CHECK(b.edges(0) == m.triangles.size() * 3 / 2);

  b.upload(reversed(m));
  CHECK(b.closed_orientation(0) == -1);

  Mesh open = m;
  open.triangles.pop_back();
  b.upload(open);
  CHECK(b.closed_orientation(0) == 0);
  REQUIRE(b.edge_groups(0).size() == 2);
  CHECK(b.edge_groups(0)[0].shared_by == 1);  // the hole's rim: 3 edges
  CHECK(b.edge_groups(0)[0].count == 6);
  CHECK(b.edge_groups(0)[1].shared_by == 2);

  Mesh flipped_one = m;
  std::swap(flipped_one.triangles[5][1], flipped_one.triangles[5][2]);
  b.upload(flipped_one);
  CHECK(b.closed_orientation(0) == 0);  // closed, but not consistently oriented

  b.upload(uncullable(m));
  CHECK(b.closed_orientation(0) == 0);

  // Two phases: each its own topology.
  auto s = std::make_shared<MeshSeries>();
  s->phases.push_back(std::make_shared<const Mesh>(m));
  s->phases.push_back(std::make_shared<const Mesh>(open));
  b.upload(*s);
  CHECK(b.closed_orientation(0) == 1);
  CHECK(b.closed_orientation(1) == 0);
}

TEST_CASE(
    "render.Overlay: culling and the distinct-edge wireframe leave every mode's picture "
    "unchanged") {
  Gl gl;
  const Projection base = test::carm_projection({{"primary_angle", 25.0},
                                                 {"secondary_angle", -10.0},
                                                 {"width", 200},
                                                 {"height", 160},
                                                 {"pixel_spacing_u", 1.4},
                                                 {"pixel_spacing_v", 1.4}});
  // A dented ellipsoid: concave in places, so the near side overlaps itself in projection.
  Mesh m = test::ellipsoid({4, -3, 6}, {40, 30, 34}, 48, 24);
  for (auto& v : m.vertices) v.x -= 14.0 * std::exp(-((v.y - 5) * (v.y - 5) + v.z * v.z) / 200.0);
  const auto f = grey(base.width, base.height);
  const Projection projections[2] = {base, mirrored(base)};
  for (int k = 0; k < 2; ++k) {
    const Projection& p = projections[k];
    for (const std::string mode : {"surface", "wireframe", "outline", "surface_outline"}) {
      INFO("mode " << mode << (k == 0 ? "" : ", mirrored projection"));
      OverlayStyle st;
      st.mode = overlay_mode_from_string(mode);
      st.opacity = 0.5f;
      OverlayRenderer r;
      // The wireframe culls nothing; its reference is the mesh itself (the degenerate triangle
      // would add a line).
      r.set_series(series_of(mode == "wireframe" ? m : uncullable(m)));
      const Image2D reference = r.render(*f, &p, 0, st, nullptr, {});
      const Image2D bare = r.render(*f, &p, -1, st, nullptr, {});
      REQUIRE(differing(reference, bare) > 300);  // the mesh is drawn
      for (const Mesh& variant : {m, reversed(m)}) {
        r.set_series(series_of(variant));
        REQUIRE(r.meshes().closed_orientation(0) != 0);  // culled
        const Image2D img = r.render(*f, &p, 0, st, nullptr, {});
        CHECK(differing(img, reference) == 0);
      }
    }
  }
}

TEST_CASE("render.Overlay wireframe: each edge once, as dark as when drawn per triangle") {
  Gl gl;
  const Projection p = test::carm_projection(
      {{"width", 160}, {"height", 128}, {"pixel_spacing_u", 1.0}, {"pixel_spacing_v", 1.0}});
  // A square of two triangles facing the source: its diagonal belongs to both triangles (drawn
  // per triangle it was blended twice), its sides to one.
  const Vec3 c = projection_centre(p), x0{0, 0, 0};
  const Vec3 view = (c - x0) / norm(c - x0);
  const Vec3 e1 = cross(view, std::abs(view.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0});
  const Vec3 a = e1 / norm(e1), b = cross(view, a);
  Mesh quad;
  quad.frame = "carm";
  for (const auto& [s, t] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}})
    quad.vertices.push_back(x0 + a * (25.0 * s) + b * (25.0 * t));
  quad.triangles = {{0, 1, 2}, {0, 2, 3}};
  OverlayRenderer r;
  r.set_series(series_of(quad));
  REQUIRE(r.meshes().edges(0) == 5);
  REQUIRE(r.meshes().closed_orientation(0) == 0);
  auto black = std::make_shared<XrayFrame>();
  black->width = p.width;
  black->height = p.height;
  black->pixels.assign(static_cast<std::size_t>(p.width) * p.height, 0);
  OverlayStyle st;
  st.mode = OverlayMode::Wireframe;
  st.opacity = 0.4f;
  st.color = {1, 0, 0, 1};
  const Image2D img = r.render(*black, &p, 0, st, nullptr, {});
  // The brightest red within a pixel of the projected midpoint of an edge.
  auto red_at = [&](const Vec3& x) {
    const auto uv = p.project(x);
    int best = 0;
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du) {
        const int u = static_cast<int>(std::lround(uv[0])) + du,
                  v = static_cast<int>(std::lround(uv[1])) + dv;
        if (u >= 0 && v >= 0 && u < img.width && v < img.height)
          best = std::max<int>(best, img.pixels[(static_cast<std::size_t>(v) * img.width + u) * 3]);
      }
    return best;
  };
  const auto& q = quad.vertices;
  const int diagonal = red_at((q[0] + q[2]) * 0.5);
  const int side = red_at((q[0] + q[1]) * 0.5);
  INFO("diagonal " << diagonal << ", side " << side);
  // Shaded colour (facing the source: about full red) times 1 - 0.6^2 = 0.64 and times 0.4.
  CHECK(side > 0.4 * 255 * 0.85);
  CHECK(side < 0.4 * 255 + 3);
  CHECK(diagonal > 0.64 * 255 * 0.85);
  CHECK(diagonal < 0.64 * 255 + 3);
  CHECK(std::abs(static_cast<double>(diagonal) / side - 1.6) < 0.1);
}
