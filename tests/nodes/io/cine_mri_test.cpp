// io.CineMri: the phantom or a DICOM series by a param — the same volumes as io.Phantom, the
// same volumes again when the phantom's DICOM files are read back, and a clear error without a
// path.
#include <catch2/catch.hpp>

#include "core/types/volume.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;

namespace {
std::vector<std::shared_ptr<const Volume>> run_source(test::NodeUnderTest& t) {
  while (t.node->generate(*t.ctx)) {
  }
  return t.ctx->out<Volume>("volume");
}
}  // namespace

TEST_CASE(
    "io.CineMri: source = phantom gives io.Phantom's volumes; source = dicom reads them back") {
  const json small{{"phases", 3}, {"seed", 7}, {"write_truth", false}};
  auto a = test::make_node(
      "io.CineMri",
      json{{"source", "phantom"}, {"phases", 3}, {"seed", 7}, {"write_truth", false}});
  auto b = test::make_node("io.Phantom", small);
  const auto va = run_source(a), vb = run_source(b);
  REQUIRE(va.size() == 3);
  REQUIRE(vb.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) REQUIRE(va[i]->voxels == vb[i]->voxels);

  const auto dir = test::temp_dir("cine_mri_dicom");
  const auto r = test::cathflow_cli("phantom --out " + test::shell_quote((dir / "cine").string()) +
                                    " --phases 3 --seed 7");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  auto c =
      test::make_node("io.CineMri", json{{"source", "dicom"}, {"path", (dir / "cine").string()}});
  const auto vc = run_source(c);
  REQUIRE(vc.size() == 3);
  REQUIRE(vc[0]->geom.size == va[0]->geom.size);
  // The DICOM files store what io.Phantom emits (12-bit integers): the same voxels.
  for (std::size_t i = 0; i < 3; ++i) REQUIRE(vc[i]->voxels == va[i]->voxels);
  // `slice` (named by io.DicomSeries' messages about incomplete stacks) is a param of ours too.
  auto one = test::make_node(
      "io.CineMri", json{{"source", "dicom"}, {"path", (dir / "cine").string()}, {"slice", 2}});
  const auto vs = run_source(one);
  REQUIRE(vs.size() == 3);
  CHECK(vs[0]->geom.size[2] == 1);
  CHECK(vs[0]->geom.size[0] == va[0]->geom.size[0]);
}

TEST_CASE("io.CineMri: source = dicom without a path is a clear error") {
  REQUIRE_THROWS_WITH(test::make_node("io.CineMri", json{{"source", "dicom"}}),
                      Catch::Contains("param 'path'") && Catch::Contains("dicom-info"));
}
