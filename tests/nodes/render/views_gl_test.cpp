// render.MeshView, render.SliceView and render.Window: camera conventions, phases, montage,
// label outlines and contours on slices, and frames shown in a window (under Xvfb).
#include <catch2/catch.hpp>
#include <cstdlib>

#include "core/types/contour.hpp"
#include "core/types/volume.hpp"
#include "render_support.hpp"

using namespace cathflow;

namespace {

struct Box {
  int x0 = 1 << 30, x1 = -1, y0 = 1 << 30, y1 = -1, n = 0;
};
// Pixels that differ from the background colour by more than 40 in any channel.
Box foreground(const Image2D& img, std::array<int, 3> bg) {
  Box b;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const auto* p = &img.pixels[(static_cast<std::size_t>(y) * img.width + x) * 3];
      bool fg = false;
      for (int c = 0; c < 3; ++c) fg = fg || std::abs(p[c] - bg[c]) > 40;
      if (!fg) continue;
      ++b.n;
      b.x0 = std::min(b.x0, x);
      b.x1 = std::max(b.x1, x);
      b.y0 = std::min(b.y0, y);
      b.y1 = std::max(b.y1, y);
    }
  return b;
}

std::shared_ptr<const Image2D> mesh_view(json params, std::shared_ptr<const MeshSeries> s,
                                         std::size_t expect = 1) {
  params["caption"] = false;
  params["background"] = "#000000";
  auto n = test::make_node("render.MeshView", params);
  n.ctx->set("series", s);
  n.fire();
  auto out = n.ctx->out<Image2D>("image");
  REQUIRE(out.size() == expect);
  return out.back();
}

}  // namespace

TEST_CASE("render.MeshView: azimuth 0 looks from the front, +90 from the patient's left") {
  // An ellipsoid long along x (left-right), short along y, offset to the patient's left.
  auto s = std::make_shared<MeshSeries>();
  s->phases.push_back(std::make_shared<const Mesh>(test::ellipsoid({0, 0, 0}, {60, 15, 25})));
  s->phases.push_back(std::make_shared<const Mesh>(test::ellipsoid({30, 0, 0}, {10, 10, 10})));
  const auto front =
      mesh_view({{"azimuth", 0.0}, {"elevation", 0.0}, {"width", 200}, {"height", 200}}, s);
  const auto side =
      mesh_view({{"azimuth", 90.0}, {"elevation", 0.0}, {"width", 200}, {"height", 200}}, s);
  const Box bf = foreground(*front, {0, 0, 0}), bs = foreground(*side, {0, 0, 0});
  INFO("front " << bf.x1 - bf.x0 << " wide, side " << bs.x1 - bs.x0);
  CHECK(bf.x1 - bf.x0 > 2.5 * (bs.x1 - bs.x0));
  CHECK(bf.n > 2000);
  // Phase 1: the small ball at +x (patient's left) appears on the image's right from the front.
  const auto ball = mesh_view(
      {{"azimuth", 0.0}, {"elevation", 0.0}, {"width", 200}, {"height", 200}, {"phase", 1}}, s);
  const Box bb = foreground(*ball, {0, 0, 0});
  CHECK(bb.n > 50);
  CHECK((bb.x0 + bb.x1) / 2 > 120);
}

TEST_CASE("render.MeshView plays every phase, or a montage of all of them") {
  const auto s = test::moving_series(6, 8.0, {-20, 0, 0}, {12, 12, 12});
  auto n = test::make_node("render.MeshView", {{"play", "all"}, {"width", 96}, {"height", 80}});
  n.ctx->set("series", s);
  n.fire();
  const auto msgs = n.ctx->take("image");
  REQUIRE(msgs.size() == 6);
  for (int k = 0; k < 6; ++k) {
    CHECK(msgs[k].set.index == k);
    CHECK(msgs[k].set.size == 6);
  }
  // The same series again does not re-render.
  n.fire();
  CHECK(n.ctx->take("image").empty());
  const auto m = mesh_view({{"play", "montage"}, {"columns", 4}, {"width", 96}, {"height", 80}}, s);
  CHECK(m->width == 4 * 96);
  CHECK(m->height == 2 * 80);
  // Phase centres move right from tile to tile.
  double prev = -1;
  for (int k = 0; k < 4; ++k) {
    Image2D tile;
    tile.width = 96;
    tile.height = 80;
    tile.channels = 3;
    for (int y = 0; y < 80; ++y)
      for (int x = 0; x < 96; ++x)
        for (int c = 0; c < 3; ++c)
          tile.pixels.push_back(
              m->pixels[(static_cast<std::size_t>(y) * m->width + k * 96 + x) * 3 + c]);
    const Box b = foreground(tile, {0, 0, 0});
    REQUIRE(b.n > 20);
    const double cx = (b.x0 + b.x1) / 2.0;
    CHECK(cx > prev);
    prev = cx;
  }
}

TEST_CASE("render.SliceView draws the slice, label outlines and the slice's contours") {
  auto vol = std::make_shared<Volume>();
  vol->geom.size = {60, 40, 12};
  vol->geom.spacing = {1.0, 1.0, 4.0};
  vol->geom.index_to_patient = Mat4::identity();
  vol->geom.index_to_patient(2, 2) = 4.0;
  vol->voxels.resize(vol->geom.voxel_count());
  for (int k = 0; k < 12; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 60; ++i) vol->voxels[vol->geom.index(i, j, k)] = static_cast<float>(i);
  auto lab = std::make_shared<LabelVolume>();
  lab->geom = vol->geom;
  lab->labels.assign(vol->geom.voxel_count(), 0);
  for (int k = 3; k < 9; ++k)
    for (int j = 10; j < 30; ++j)
      for (int i = 10; i < 25; ++i) lab->labels[lab->geom.index(i, j, k)] = 1;
  auto cs = std::make_shared<ContourStack>();
  ContourSlice sl;
  sl.slice_index = 6;
  Contour c;
  for (int t = 0; t < 64; ++t)
    c.samples.push_back({42 + 8 * std::cos(t * 0.0982), 20 + 8 * std::sin(t * 0.0982), 24.0});
  sl.contours.push_back(c);
  cs->slices.push_back(sl);

  auto n = test::make_node("render.SliceView", {{"slice", 6}, {"caption", false}});
  n.ctx->set("volume", std::shared_ptr<const Volume>(vol));
  n.ctx->set("labels", std::shared_ptr<const LabelVolume>(lab));
  n.ctx->set("contours", std::shared_ptr<const ContourStack>(cs));
  n.fire();
  auto img = n.ctx->out<Image2D>("image").at(0);
  cv::imwrite((test::temp_dir("slice_view") / "slice.png").string(), test::to_bgr(*img));
  REQUIRE(img->width == 60);
  REQUIRE(img->height == 40);
  auto px = [&](int x, int y) { return &img->pixels[(static_cast<std::size_t>(y) * 60 + x) * 3]; };
  // grey ramp left to right (min..max window)
  CHECK(px(2, 35)[0] < 20);
  CHECK(px(57, 35)[0] > 230);
  CHECK(px(30, 35)[0] == px(30, 35)[1]);
  // label 1 outline in red on the box's edge, not inside
  CHECK(px(10, 20)[0] > 200);
  CHECK(px(10, 20)[1] < 100);
  CHECK(px(17, 20)[1] == px(17, 20)[0]);  // inside: grey
  // the contour (cyan) crosses x = 50 at y = 20
  bool cyan = false;
  for (int x = 48; x <= 51; ++x) cyan = cyan || (px(x, 20)[2] > 200 && px(x, 20)[0] < 120);
  CHECK(cyan);
  // a coronal cut (axis j): square mm pixels, k up: 60 x 48
  auto nj = test::make_node("render.SliceView", {{"axis", "j"}, {"slice", 20}});
  nj.ctx->set("volume", std::shared_ptr<const Volume>(vol));
  nj.fire();
  auto ij = nj.ctx->out<Image2D>("image").at(0);
  CHECK(ij->width == 60);
  CHECK(ij->height == 48);
  // out-of-range slice: a clear error
  auto bad = test::make_node("render.SliceView", {{"slice", 40}});
  bad.ctx->set("volume", std::shared_ptr<const Volume>(vol));
  REQUIRE_THROWS_WITH(bad.fire(), Catch::Contains("slice 40") && Catch::Contains("below 12"));
}

TEST_CASE("render.Window shows frames in a window (needs a display: Xvfb in CI)") {
  if (!std::getenv("DISPLAY")) {
    WARN("SKIPPED: no DISPLAY (run under xvfb-run -a)");
    return;
  }
  auto n = test::make_node("render.Window", {{"echo", true}, {"title", "cathflow test"}});
  for (int k = 0; k < 3; ++k) {
    auto img = std::make_shared<Image2D>();
    img->width = 160;
    img->height = 120;
    img->channels = 3;
    for (int y = 0; y < 120; ++y)
      for (int x = 0; x < 160; ++x) {
        img->pixels.push_back(x < 80 ? 255 : 0);
        img->pixels.push_back(static_cast<std::uint8_t>(k * 100));
        img->pixels.push_back(y < 60 ? 0 : 255);
      }
    n.ctx->set("image", std::shared_ptr<const Image2D>(img), k);
    n.fire();
  }
  auto shown = n.ctx->out<Image2D>("shown");
  REQUIRE(shown.size() == 3);
  const auto& s = *shown.back();
  REQUIRE(s.width == 160);
  REQUIRE(s.height == 120);
  const auto* tl = &s.pixels[(static_cast<std::size_t>(20) * 160 + 20) * 3];
  const auto* br = &s.pixels[(static_cast<std::size_t>(100) * 160 + 140) * 3];
  CHECK(tl[0] > 240);
  CHECK(tl[2] < 15);
  CHECK(std::abs(tl[1] - 200) < 3);
  CHECK(br[0] < 15);
  CHECK(br[2] > 240);
  n.node->finish(*n.ctx);
}
