// Calibration files: the documented example parses; every kind of bad field gives a
// CalibrationError naming the file, the field, what was expected and what was found; random
// corruptions never produce anything but a CalibrationError.
#include "nodes/registration/calibration.hpp"

#include <catch2/catch.hpp>
#include <random>

#include "nodes/registration/rigid.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::registration;

namespace {

const char* kMinimal = R"({
  "format": "cathflow-calibration", "version": 1, "date": "2026-11-30",
  "units": {"length": "mm"},
  "transforms": [{"from": "mr_table", "to": "xray_table", "translation": [1, 2, 3]}]
})";

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto p = s.find(from);
  REQUIRE(p != std::string::npos);
  return s.replace(p, from.size(), to);
}

// Parses `text` expecting an error at `field` whose message contains every snippet.
void expect_error(const std::string& text, const std::string& field,
                  std::initializer_list<const char*> snippets) {
  try {
    parse_calibration(text, "site.json");
    FAIL("no error for: " << text);
  } catch (const CalibrationError& e) {
    INFO(e.what());
    CHECK(e.file() == "site.json");
    CHECK(e.field() == field);
    const std::string msg = e.what();
    CHECK(msg.rfind("site.json: ", 0) == 0);
    for (const char* s : snippets) CHECK_THAT(msg, Catch::Contains(s));
  }
}

}  // namespace

TEST_CASE("the documented example calibration parses", "[registration][calibration]") {
  const auto path = test::source_dir() / "graphs" / "calibration" / "xmr_example.json";
  const CalibrationFile f = read_calibration_file(path);
  CHECK(f.date == "2026-11-30");
  CHECK(f.length_unit == "mm");
  REQUIRE(f.transforms.size() == 4);
  const Transform tt = f.require("mr_table", "xray_table");
  CHECK(norm(translation_of(tt.matrix) - Vec3{1.8, -0.6, -3150.4}) < 1e-12);
  CHECK(rotation_angle_rad(tt.matrix) == 0);
  // Inverse direction on request.
  const Transform back = f.require("xray_table", "mr_table");
  CHECK(norm(back.apply(tt.apply({10, 20, 30})) - Vec3{10, 20, 30}) < 1e-9);
  const Transform cm = f.require_to("carm");
  CHECK(cm.from == "carm_marker");
  CHECK(std::abs(rotation_angle_rad(cm.matrix) * kRadToDeg - 90) < 1e-9);
  // rotation_xyz [90, 0, 0]: the marker's +y becomes the C-arm's +z.
  CHECK(norm(cm.matrix.transform_vector({0, 1, 0}) - Vec3{0, 0, 1}) < 1e-12);
  REQUIRE(f.carm);
  CHECK(f.carm->source_to_image_mm == 1200);
  CHECK(f.carm->width == 1024);
  CHECK(f.carm->principal_point->at(0) == 511.5);

  const CalibrationFile fid = read_calibration_file(test::source_dir() / "graphs" / "calibration" /
                                                    "fiducials_example.json");
  REQUIRE(fid.fiducials);
  CHECK(fid.fiducials->frame == "carm");
  CHECK(fid.fiducials->points.size() == 6);
}

TEST_CASE("calibration units convert to mm and degrees", "[registration][calibration]") {
  const std::string cm =
      replace(replace(kMinimal, "\"mm\"", "\"cm\", \"angle\": \"rad\""), "[1, 2, 3]}",
              "[1, 2, 3], \"rotation_xyz\": [0, 0, 1.5707963267948966]}");
  const CalibrationFile f = parse_calibration(cm, "site.json");
  const Transform& t = f.transforms.at(0);
  CHECK(norm(translation_of(t.matrix) - Vec3{10, 20, 30}) < 1e-12);
  CHECK(norm(t.matrix.transform_vector({1, 0, 0}) - Vec3{0, 1, 0}) < 1e-12);
  const std::string m = replace(kMinimal, "\"mm\"", "\"m\"");
  CHECK(translation_of(parse_calibration(m, "x").transforms[0].matrix).z == 3000);
  const std::string mat =
      replace(kMinimal, "[1, 2, 3]}",
              "[1, 2, 3], \"rotation_matrix\": [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}");
  CHECK(norm(parse_calibration(mat, "x").transforms[0].matrix.transform_vector({1, 0, 0}) -
             Vec3{0, 1, 0}) < 1e-15);
}

TEST_CASE("bad calibration fields give errors naming file, field, expected and found",
          "[registration][calibration]") {
  const std::string base = kMinimal;
  expect_error("{\"format\": ", "", {"expected a JSON document", "invalid JSON at line 1"});
  expect_error("[1, 2]", "", {"a calibration file (a JSON object)", "found an array"});
  expect_error(replace(base, "\"cathflow-calibration\"", "\"cathflow-graph\""), "/format",
               {"expected \"cathflow-calibration\"", "found the string \"cathflow-graph\""});
  expect_error(replace(base, "\"version\": 1", "\"version\": 2"), "/version",
               {"newer than this cathflow", "found the number 2"});
  expect_error(replace(base, "\"date\": \"2026-11-30\",", ""), "/date",
               {"ISO 8601", "nothing (the field is missing)"});
  expect_error(replace(base, "2026-11-30", "2026-02-30"), "/date",
               {"found the string \"2026-02-30\""});
  expect_error(replace(base, "2026-11-30", "30/11/2026"), "/date", {"YYYY-MM-DD"});
  expect_error(replace(base, "\"mm\"", "\"inch\""), "/units/length",
               {"\"mm\", \"cm\" or \"m\"", "found the string \"inch\""});
  expect_error(replace(base, "\"units\": {\"length\": \"mm\"},", ""), "/units",
               {"nothing (the field is missing)"});
  expect_error(replace(base, "[1, 2, 3]", "[1, 2]"), "/transforms/0/translation",
               {"an array of 3 numbers (mm)", "found an array of 2 element(s)"});
  expect_error(replace(base, "[1, 2, 3]", "[1, \"2\", 3]"), "/transforms/0/translation/1",
               {"a number (mm)", "found the string \"2\""});
  expect_error(replace(base, "[1, 2, 3]", "[1, 2, 1e999]"), "", {"invalid JSON"});
  expect_error(replace(base, "\"translation\"", "\"translaton\""), "/transforms/0/translaton",
               {"one of the keys from, to, translation", "the unknown key \"translaton\""});
  expect_error(replace(base, "\"from\": \"mr_table\", ", ""), "/transforms/0/from",
               {"a frame name", "nothing (the field is missing)"});
  expect_error(replace(base, "\"mr_table\"", "\"mr table\""), "/transforms/0/from",
               {"letters, digits", "found the string \"mr table\""});
  expect_error(replace(base, "\"xray_table\"", "\"mr_table\""), "/transforms/0/to",
               {"a frame other than \"from\""});
  expect_error(replace(base, "[1, 2, 3]}", "[1, 2, 3], \"rotation_xyz\": [0, 0, 90]}"),
               "/units/angle", {"an angle unit", "rotation_xyz is an angle"});
  expect_error(replace(base, "[1, 2, 3]}",
                       "[1, 2, 3], \"rotation_matrix\": [[1, 0, 0], [0, 1, 0], [0, 0, 1.01]]}"),
               "/transforms/0/rotation_matrix", {"orthonormal", "away from orthonormal"});
  expect_error(replace(base, "[1, 2, 3]}",
                       "[1, 2, 3], \"rotation_matrix\": [[-1, 0, 0], [0, 1, 0], [0, 0, 1]]}"),
               "/transforms/0/rotation_matrix", {"determinant +1"});
  expect_error(replace(base, "[1, 2, 3]}]",
                       "[1, 2, 3]}, {\"from\": \"xray_table\", \"to\": "
                       "\"mr_table\", \"translation\": [0, 0, 0]}]"),
               "/transforms/1", {"one transform per pair of frames", "/transforms/0"});
  expect_error(replace(base, "\"transforms\"", "\"transform\""), "/transform",
               {"the unknown key \"transform\""});

  const std::string carm = replace(
      base, "\"transforms\"",
      "\"carm\": {\"source_to_image\": 700, \"source_to_isocentre\": 800, \"pixel_spacing\": "
      "[0.2, 0.2], \"image_size\": [1024, 1024]}, \"transforms\"");
  expect_error(carm, "/carm/source_to_image", {"more than source_to_isocentre", "found 700"});
  expect_error(replace(carm, "[1024, 1024]", "[1024, 0]"), "/carm/image_size/1",
               {"an integer 1..65535"});
  expect_error(replace(carm, "\"pixel_spacing\": [0.2, 0.2], ", ""), "/carm/pixel_spacing",
               {"nothing (the field is missing)"});

  const std::string fid = replace(
      base, "\"transforms\"",
      "\"fiducials\": {\"frame\": \"patient\", \"points\": [{\"name\": \"A\", \"position\": [0, 0, "
      "0], \"pixel\": [1, 2]}, {\"name\": \"A\", \"position\": [1, 0, 0], \"pixel\": [3, 4]}]}, "
      "\"transforms\"");
  expect_error(fid, "/fiducials/points/1/name", {"a name used by no other fiducial"});
  const std::string fid_ok =
      replace(fid, "{\"name\": \"A\", \"position\": [1", "{\"name\": \"B\", \"position\": [1");
  CHECK(parse_calibration(fid_ok, "x").fiducials->points.size() == 2);
  expect_error(replace(fid_ok, "[3, 4]", "[3]"), "/fiducials/points/1/pixel",
               {"2 numbers (pixels)"});

  // Asking for a transform the file lacks lists what it has.
  const CalibrationFile f = parse_calibration(base, "site.json");
  CHECK_THROWS_WITH(f.require("table_marker", "xray_table"),
                    Catch::Contains("site.json: /transforms: expected a transform from "
                                    "\"table_marker\" to \"xray_table\"") &&
                        Catch::Contains("only: mr_table -> xray_table"));
  CHECK_THROWS_WITH(f.require_to("carm"), Catch::Contains("exactly one transform to \"carm\""));
  CHECK_THROWS_WITH(read_calibration_file(test::temp_dir("reg_cal") / "absent.json"),
                    Catch::Contains("absent.json: /: expected an existing calibration file, "
                                    "found no such file"));
}

TEST_CASE("corrupted calibration text only ever gives CalibrationError",
          "[registration][calibration]") {
  const std::string example =
      test::read_text(test::source_dir() / "graphs" / "calibration" / "xmr_example.json");
  REQUIRE_FALSE(example.empty());
  std::mt19937 rng(11);
  const std::string alphabet = "{}[]\",:0123456789.-+eE truefalsnul\\/\x01\xff";
  int errors = 0, parsed = 0;
  for (int n = 0; n < 3000; ++n) {
    std::string s = example;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t pos = rng() % s.size();
      switch (rng() % 3) {
        case 0:
          s[pos] = alphabet[rng() % alphabet.size()];
          break;
        case 1:
          s.erase(pos, 1 + rng() % 8);
          break;
        default:
          s.insert(pos, 1, alphabet[rng() % alphabet.size()]);
          break;
      }
    }
    try {
      parse_calibration(s, "fuzz.json");
      ++parsed;
    } catch (const CalibrationError& e) {
      ++errors;
      CHECK(std::string(e.what()).rfind("fuzz.json: ", 0) == 0);
    }
    // Any other exception type escapes and fails the test.
  }
  INFO("parsed " << parsed << ", rejected " << errors);
  CHECK(errors > 0);
}
