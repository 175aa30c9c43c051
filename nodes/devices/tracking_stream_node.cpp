// nodes/devices/tracking_stream_node.cpp — devices.TrackingStream: time-stamped poses of tracked
// tools (X-ray table, C-arm) from a recorded file, CSV or JSON lines, as a Pose stream.
//
// CSV: a header row, then one pose per row:
//   time_s,tool,valid,r00,r01,r02,tx,r10,r11,r12,ty,r20,r21,r22,tz
// (the top three rows of the 4x4 tool-to-reference matrix, row-major, millimetres).
// JSON lines: one object per line, {"time_s": 1.25, "tool": "carm", "valid": true,
// "matrix": [16 numbers, row-major]} (12 numbers = the top three rows). Blank lines and lines
// starting with '#' are skipped. Rows must be in time order. Errors name file, line and field.
#include <charconv>
#include <cmath>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"

namespace cathflow::devices {
namespace {

class TrackingStream final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "devices.TrackingStream",
               "Plays recorded tracking data: one Pose per row of a CSV file (header time_s,tool,"
               "valid,r00,r01,r02,tx,r10,r11,r12,ty,r20,r21,r22,tz) or a JSON-lines file "
               "({\"time_s\", \"tool\", \"valid\", \"matrix\": 16 or 12 numbers, row-major}); "
               "each pose maps the tool's frame (named by `tool`) to `reference_frame`, in mm. "
               "Rows must be in time order; the message timestamp is start_s + time_s.")
        .output("poses", "Pose", "the poses, in time order")
        .param(ParamDecl::path("path", "", "the recording (.csv or .jsonl/.json)"))
        .param(ParamDecl::string("reference_frame", "tracker",
                                 "frame name the poses map into (Transform::to)"))
        .param(ParamDecl::string("tool", "", "only this tool's poses (empty = all)"))
        .param(ParamDecl::real("start_s", 0, "run-clock time of time_s = 0")
                   .range(-1e9, 1e9)
                   .with_unit("s"))
        .source();
  }

  void configure(const Params& p) override {
    const auto path = p.get_path("path");
    if (path.empty())
      throw std::runtime_error("param 'path': expected a tracking file, found an empty path");
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path.string() + ": expected a readable file, found none");
    const std::string ref = p.get_string("reference_frame");
    const std::string only = p.get_string("tool");
    const double start = p.get_float("start_s");
    const std::string ext = path.extension().string();
    const bool jsonl = ext == ".jsonl" || ext == ".json" || ext == ".ndjson";
    std::string line;
    long line_no = 0;
    bool header = !jsonl;
    double last_t = -1e300;
    auto where = [&](const std::string& field) {
      return path.string() + ":" + std::to_string(line_no) + ": " + field + ": ";
    };
    while (std::getline(in, line)) {
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      const auto first = line.find_first_not_of(" \t");
      if (first == std::string::npos || line[first] == '#') continue;
      Pose pose;
      double t = 0;
      std::vector<double> m;
      if (jsonl) {
        nlohmann::json j;
        try {
          j = nlohmann::json::parse(line);
        } catch (const std::exception& e) {
          throw std::runtime_error(where("line") + "expected a JSON object, found: " + e.what());
        }
        if (!j.is_object() || !j.contains("time_s") || !j["time_s"].is_number())
          throw std::runtime_error(
              where("time_s") + "expected a number, found " +
              (j.is_object() && j.contains("time_s") ? j["time_s"].dump() : "none"));
        t = j["time_s"].get<double>();
        pose.tool = j.value("tool", std::string());
        pose.valid = j.value("valid", true);
        if (!j.contains("matrix") || !j["matrix"].is_array())
          throw std::runtime_error(where("matrix") +
                                   "expected an array of 16 or 12 numbers, found " +
                                   (j.contains("matrix") ? j["matrix"].dump() : "none"));
        for (const auto& v : j["matrix"]) {
          if (!v.is_number())
            throw std::runtime_error(where("matrix") + "expected numbers, found " + v.dump());
          m.push_back(v.get<double>());
        }
        if (m.size() != 16 && m.size() != 12)
          throw std::runtime_error(where("matrix") + "expected 16 or 12 numbers, found " +
                                   std::to_string(m.size()));
      } else {
        std::vector<std::string> cols;
        std::stringstream ss(line);
        std::string c;
        while (std::getline(ss, c, ',')) cols.push_back(c);
        if (header) {
          if (cols.size() != 15 || cols[0] != "time_s")
            throw std::runtime_error(where("header") +
                                     "expected time_s,tool,valid,r00,r01,r02,tx,r10,r11,r12,ty,"
                                     "r20,r21,r22,tz, found '" +
                                     line + "'");
          header = false;
          continue;
        }
        if (cols.size() != 15)
          throw std::runtime_error(where("row") + "expected 15 columns, found " +
                                   std::to_string(cols.size()));
        auto num = [&](std::size_t i, const char* name) {
          double v = 0;
          const std::string& s = cols[i];
          auto [p2, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
          if (ec != std::errc() || p2 != s.data() + s.size() || !std::isfinite(v))
            throw std::runtime_error(where(std::string("column ") + name) +
                                     "expected a number, found '" + s + "'");
          return v;
        };
        t = num(0, "time_s");
        pose.tool = cols[1];
        if (cols[2] != "0" && cols[2] != "1" && cols[2] != "true" && cols[2] != "false")
          throw std::runtime_error(where("column valid") + "expected 0/1/true/false, found '" +
                                   cols[2] + "'");
        pose.valid = cols[2] == "1" || cols[2] == "true";
        static const char* names[12] = {"r00", "r01", "r02", "tx",  "r10", "r11",
                                        "r12", "ty",  "r20", "r21", "r22", "tz"};
        for (int i = 0; i < 12; ++i) m.push_back(num(3 + i, names[i]));
      }
      if (!(t >= last_t))
        throw std::runtime_error(where("time_s") + "expected times in order (>= " +
                                 std::to_string(last_t) + "), found " + std::to_string(t));
      last_t = t;
      if (!only.empty() && pose.tool != only) continue;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) pose.transform.matrix(r, c) = m[r * 4 + c];
      if (m.size() == 16)
        for (int c = 0; c < 4; ++c) pose.transform.matrix(3, c) = m[12 + c];
      pose.transform.from = pose.tool.empty() ? "tool" : pose.tool;
      pose.transform.to = ref;
      pose.timestamp_ns = static_cast<std::int64_t>(std::llround((start + t) * 1e9));
      poses_.push_back(std::move(pose));
    }
    if (header && !jsonl)
      throw std::runtime_error(path.string() + ": expected a CSV header row, found an empty file");
  }

  bool generate(Context& ctx) override {
    if (next_ >= poses_.size()) return false;
    const Pose& p = poses_[next_];
    EmitMeta meta;
    meta.timestamp_ns = p.timestamp_ns;
    meta.seq = next_;
    ctx.emit("poses", std::make_shared<const Pose>(p), meta);
    ++next_;
    return next_ < poses_.size();
  }

 private:
  std::vector<Pose> poses_;
  std::size_t next_ = 0;
};
CATHFLOW_REGISTER_NODE(TrackingStream);

}  // namespace
}  // namespace cathflow::devices
