// The calibration-file reader: strict JSON checking with messages that name the file, the JSON
// pointer of the field, what was expected and what was found (format in calibration.hpp).
#include "nodes/registration/calibration.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "nodes/registration/rigid.hpp"

namespace cathflow::registration {

CalibrationError::CalibrationError(std::string file, std::string field, std::string expected,
                                   std::string found)
    : std::runtime_error(file + ": " + (field.empty() ? std::string("/") : field) + ": expected " +
                         expected + ", found " + found),
      file_(std::move(file)),
      field_(std::move(field)),
      expected_(std::move(expected)),
      found_(std::move(found)) {}

namespace {

using njson = nlohmann::json;

constexpr const char* kFormat = "cathflow-calibration";
constexpr int kVersion = 1;

std::string describe_value(const njson* v) {
  if (v == nullptr) return "nothing (the field is missing)";
  std::string text;
  try {
    text = v->dump();
  } catch (const std::exception&) {
    text = "?";
  }
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  switch (v->type()) {
    case njson::value_t::null:
      return "null";
    case njson::value_t::boolean:
      return "the boolean " + text;
    case njson::value_t::string:
      return "the string " + text;
    case njson::value_t::number_integer:
    case njson::value_t::number_unsigned:
    case njson::value_t::number_float:
      return "the number " + text;
    case njson::value_t::array:
      return "an array of " + std::to_string(v->size()) + " element(s) " + text;
    case njson::value_t::object:
      return "an object " + text;
    default:
      return text;
  }
}

// JSON pointer escaping of a key (RFC 6901).
std::string ptr_key(const std::string& key) {
  std::string r;
  for (char c : key) {
    if (c == '~')
      r += "~0";
    else if (c == '/')
      r += "~1";
    else
      r += c;
  }
  return r;
}

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& expected,
                         const njson* found) const {
    throw CalibrationError(file_, path, expected, describe_value(found));
  }
  [[noreturn]] void fail_text(const std::string& path, const std::string& expected,
                              const std::string& found) const {
    throw CalibrationError(file_, path, expected, found);
  }

  const njson& object(const njson& v, const std::string& path, const std::string& what) const {
    if (!v.is_object()) fail(path, what + " (a JSON object)", &v);
    return v;
  }

  /// Rejects keys other than `allowed` (and "doc"/"description").
  void only_keys(const njson& obj, const std::string& path,
                 std::initializer_list<const char*> allowed) const {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      const std::string& k = it.key();
      if (k == "doc" || k == "description") {
        if (!it->is_string()) fail(path + "/" + ptr_key(k), "a text string", &*it);
        continue;
      }
      bool ok = false;
      for (const char* a : allowed) ok = ok || k == a;
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
        list += ", doc, description";
        fail_text(path + "/" + ptr_key(k), "one of the keys " + list,
                  "the unknown key \"" + k + "\"");
      }
    }
  }

  const njson* get(const njson& obj, const char* key) const {
    auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
  }
  const njson& need(const njson& obj, const std::string& path, const char* key,
                    const std::string& expected) const {
    const njson* v = get(obj, key);
    if (!v) fail(path + "/" + key, expected, nullptr);
    return *v;
  }

  double number(const njson& v, const std::string& path, const std::string& expected) const {
    if (!v.is_number()) fail(path, expected, &v);
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(path, expected + " (finite)", &v);
    return d;
  }
  std::string text(const njson& v, const std::string& path, const std::string& expected) const {
    if (!v.is_string()) fail(path, expected, &v);
    return v.get<std::string>();
  }
  std::vector<double> numbers(const njson& v, const std::string& path, std::size_t n,
                              const std::string& unit) const {
    const std::string expected =
        "an array of " + std::to_string(n) + " numbers" + (unit.empty() ? "" : " (" + unit + ")");
    if (!v.is_array() || v.size() != n) fail(path, expected, &v);
    std::vector<double> r;
    for (std::size_t i = 0; i < n; ++i)
      r.push_back(number(v[i], path + "/" + std::to_string(i),
                         "a number" + (unit.empty() ? "" : " (" + unit + ")")));
    return r;
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

bool valid_date(const std::string& s) {
  // YYYY-MM-DD, optionally followed by THH:MM or THH:MM:SS (fraction allowed) and Z or +hh:mm.
  auto digits = [&](std::size_t pos, std::size_t n) {
    if (pos + n > s.size()) return false;
    for (std::size_t i = pos; i < pos + n; ++i)
      if (s[i] < '0' || s[i] > '9') return false;
    return true;
  };
  auto val = [&](std::size_t pos, std::size_t n) { return std::stoi(s.substr(pos, n)); };
  if (s.size() < 10 || !digits(0, 4) || s[4] != '-' || !digits(5, 2) || s[7] != '-' ||
      !digits(8, 2))
    return false;
  const int y = val(0, 4), m = val(5, 2), d = val(8, 2);
  static const int mdays[] = {31, 29, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  if (y < 1900 || m < 1 || m > 12 || d < 1 || d > mdays[m - 1]) return false;
  const bool leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
  if (m == 2 && d == 29 && !leap) return false;
  if (s.size() == 10) return true;
  std::size_t p = 10;
  if (s[p] != 'T' && s[p] != ' ') return false;
  ++p;
  if (!digits(p, 2) || p + 2 >= s.size() || s[p + 2] != ':' || !digits(p + 3, 2)) return false;
  if (val(p, 2) > 23 || val(p + 3, 2) > 59) return false;
  p += 5;
  if (p < s.size() && s[p] == ':') {
    if (!digits(p + 1, 2) || val(p + 1, 2) > 60) return false;
    p += 3;
    if (p < s.size() && s[p] == '.') {
      ++p;
      if (!digits(p, 1)) return false;
      while (p < s.size() && s[p] >= '0' && s[p] <= '9') ++p;
    }
  }
  if (p == s.size()) return true;
  if (s[p] == 'Z') return p + 1 == s.size();
  if (s[p] == '+' || s[p] == '-')
    return p + 6 == s.size() && digits(p + 1, 2) && s[p + 3] == ':' && digits(p + 4, 2);
  return false;
}

struct Units {
  double length_to_mm = 1;
  std::optional<double> angle_to_deg;  // unset when the file gave no angle unit
  std::string length, angle;
};

Units read_units(const Reader& r, const njson& root) {
  const njson& u = r.object(r.need(root, "", "units", "an object {\"length\": \"mm\", ...}"),
                            "/units", "the units of the file");
  r.only_keys(u, "/units", {"length", "angle"});
  Units out;
  out.length = r.text(r.need(u, "/units", "length", "a length unit: \"mm\", \"cm\" or \"m\""),
                      "/units/length", "a length unit: \"mm\", \"cm\" or \"m\"");
  if (out.length == "mm")
    out.length_to_mm = 1;
  else if (out.length == "cm")
    out.length_to_mm = 10;
  else if (out.length == "m")
    out.length_to_mm = 1000;
  else
    r.fail("/units/length", "a length unit: \"mm\", \"cm\" or \"m\"", &u["length"]);
  if (const njson* a = r.get(u, "angle")) {
    out.angle = r.text(*a, "/units/angle", "an angle unit: \"deg\" or \"rad\"");
    if (out.angle == "deg")
      out.angle_to_deg = 1;
    else if (out.angle == "rad")
      out.angle_to_deg = kRadToDeg;
    else
      r.fail("/units/angle", "an angle unit: \"deg\" or \"rad\"", a);
  }
  return out;
}

double angle_factor(const Reader& r, const Units& u, const std::string& path) {
  if (!u.angle_to_deg)
    r.fail_text("/units/angle",
                "an angle unit (\"deg\" or \"rad\") because " + path + " is an angle",
                "nothing (the field is missing)");
  return *u.angle_to_deg;
}

std::string frame_name(const Reader& r, const njson& obj, const std::string& path,
                       const char* key) {
  const std::string p = path + "/" + key;
  const std::string name =
      r.text(r.need(obj, path, key, "a frame name (text)"), p, "a frame name (text)");
  bool ok = !name.empty();
  for (char c : name)
    ok = ok && (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-');
  if (!ok) r.fail(p, "a frame name of letters, digits, '_' or '-' (e.g. \"mr_table\")", &obj[key]);
  return name;
}

Transform read_transform(const Reader& r, const Units& u, const njson& v, const std::string& path) {
  r.object(v, path, "a transform {\"from\", \"to\", \"translation\", ...}");
  r.only_keys(v, path, {"from", "to", "translation", "rotation_xyz", "rotation_matrix"});
  Transform t;
  t.from = frame_name(r, v, path, "from");
  t.to = frame_name(r, v, path, "to");
  if (t.from == t.to)
    r.fail(path + "/to", "a frame other than \"from\" (\"" + t.from + "\")", &v["to"]);
  const auto tr =
      r.numbers(r.need(v, path, "translation", "an array of 3 numbers (" + u.length + ")"),
                path + "/translation", 3, u.length);
  Mat4 rot;
  const njson* xyz = r.get(v, "rotation_xyz");
  const njson* mat = r.get(v, "rotation_matrix");
  if (xyz && mat)
    r.fail_text(path + "/rotation_matrix", "either rotation_xyz or rotation_matrix, not both",
                "both");
  if (xyz) {
    const double f = angle_factor(r, u, path + "/rotation_xyz");
    const auto a = r.numbers(*xyz, path + "/rotation_xyz", 3, u.angle);
    for (int i = 0; i < 3; ++i)
      if (std::abs(a[i] * f) > 360)
        r.fail(path + "/rotation_xyz/" + std::to_string(i), "an angle within +-360 degrees",
               &(*xyz)[i]);
    rot = rotation_xyz_deg({a[0] * f, a[1] * f, a[2] * f});
  } else if (mat) {
    const std::string mp = path + "/rotation_matrix";
    if (!mat->is_array() || mat->size() != 3) r.fail(mp, "3 rows of 3 numbers", mat);
    for (int i = 0; i < 3; ++i) {
      const auto row = r.numbers((*mat)[i], mp + "/" + std::to_string(i), 3, "");
      for (int j = 0; j < 3; ++j) rot(i, j) = row[j];
    }
    const double e = rigidity_error(rot);
    if (e > 1e-6) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "a matrix %.3g away from orthonormal with determinant +1", e);
      r.fail_text(mp, "a rotation (orthonormal rows, determinant +1, within 1e-6)", buf);
    }
  }
  t.matrix = Mat4::translation(Vec3{tr[0], tr[1], tr[2]} * u.length_to_mm) * rot;
  return t;
}

CArmGeometry read_carm(const Reader& r, const Units& u, const njson& v) {
  const std::string path = "/carm";
  r.object(v, path, "the C-arm geometry");
  r.only_keys(v, path,
              {"source_to_image", "source_to_isocentre", "pixel_spacing", "image_size",
               "principal_point", "primary_angle", "secondary_angle"});
  CArmGeometry g;
  const std::string len = "a number (" + u.length + ")";
  g.source_to_image_mm =
      r.number(r.need(v, path, "source_to_image", len), path + "/source_to_image", len) *
      u.length_to_mm;
  g.source_to_isocentre_mm =
      r.number(r.need(v, path, "source_to_isocentre", len), path + "/source_to_isocentre", len) *
      u.length_to_mm;
  const auto sp =
      r.numbers(r.need(v, path, "pixel_spacing", "an array of 2 numbers (" + u.length + ")"),
                path + "/pixel_spacing", 2, u.length);
  g.pixel_spacing_mm = {sp[0] * u.length_to_mm, sp[1] * u.length_to_mm};
  const njson& sz =
      r.need(v, path, "image_size", "an array of 2 integers [width, height] (pixels)");
  if (!sz.is_array() || sz.size() != 2)
    r.fail(path + "/image_size", "an array of 2 integers [width, height] (pixels)", &sz);
  for (int i = 0; i < 2; ++i) {
    const njson& e = sz[i];
    const std::string ep = path + "/image_size/" + std::to_string(i);
    if (!e.is_number_integer() || e.get<std::int64_t>() < 1 || e.get<std::int64_t>() > 65535)
      r.fail(ep, "an integer 1..65535 (pixels)", &e);
    (i == 0 ? g.width : g.height) = static_cast<int>(e.get<std::int64_t>());
  }
  if (const njson* pp = r.get(v, "principal_point")) {
    const auto p = r.numbers(*pp, path + "/principal_point", 2, "pixels");
    g.principal_point = std::array<double, 2>{p[0], p[1]};
  }
  if (const njson* a = r.get(v, "primary_angle"))
    g.primary_angle_deg = r.number(*a, path + "/primary_angle", "a number (" + u.angle + ")") *
                          angle_factor(r, u, path + "/primary_angle");
  if (const njson* a = r.get(v, "secondary_angle"))
    g.secondary_angle_deg = r.number(*a, path + "/secondary_angle", "a number (" + u.angle + ")") *
                            angle_factor(r, u, path + "/secondary_angle");
  // Semantic checks, reported against the field they concern.
  const auto problems = geometry_problems(g);
  if (!problems.empty()) {
    const std::string& p0 = problems.front();
    std::string field = p0.substr(0, p0.find(':'));
    static const std::map<std::string, std::string> to_key{
        {"primary_angle_deg", "primary_angle"},
        {"secondary_angle_deg", "secondary_angle"},
        {"source_to_image_mm", "source_to_image"},
        {"source_to_isocentre_mm", "source_to_isocentre"},
        {"width", "image_size"},
        {"height", "image_size"}};
    auto it = to_key.find(field);
    const std::string key = it != to_key.end()             ? it->second
                            : field.rfind("pixel", 0) == 0 ? "pixel_spacing"
                                                           : "principal_point";
    const std::string rest = p0.substr(p0.find("expected ") + 9);
    const auto f = rest.find(", found ");
    r.fail_text(path + "/" + key, rest.substr(0, f),
                f == std::string::npos ? "?" : rest.substr(f + 8) + " (converted to mm / degrees)");
  }
  return g;
}

FiducialSet read_fiducials(const Reader& r, const Units& u, const njson& v) {
  const std::string path = "/fiducials";
  r.object(v, path, "the fiducial markers");
  r.only_keys(v, path, {"frame", "points"});
  FiducialSet fs;
  fs.frame = frame_name(r, v, path, "frame");
  const njson& pts = r.need(v, path, "points", "an array of fiducials");
  if (!pts.is_array() || pts.empty())
    r.fail(path + "/points", "a non-empty array of {\"name\", \"position\", \"pixel\"}", &pts);
  std::set<std::string> names;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const std::string p = path + "/points/" + std::to_string(i);
    r.object(pts[i], p, "a fiducial {\"name\", \"position\", \"pixel\"}");
    r.only_keys(pts[i], p, {"name", "position", "pixel"});
    Fiducial f;
    f.name = r.text(r.need(pts[i], p, "name", "a name (text)"), p + "/name", "a name (text)");
    if (!names.insert(f.name).second)
      r.fail(p + "/name", "a name used by no other fiducial", &pts[i]["name"]);
    const auto pos =
        r.numbers(r.need(pts[i], p, "position", "an array of 3 numbers (" + u.length + ")"),
                  p + "/position", 3, u.length);
    f.position_mm = Vec3{pos[0], pos[1], pos[2]} * u.length_to_mm;
    const auto px = r.numbers(r.need(pts[i], p, "pixel", "an array of 2 numbers (pixels)"),
                              p + "/pixel", 2, "pixels");
    f.pixel = {px[0], px[1]};
    fs.points.push_back(f);
  }
  return fs;
}

std::string line_col(std::string_view text, std::size_t byte) {
  std::size_t line = 1, col = 1;
  for (std::size_t i = 0; i < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return "line " + std::to_string(line) + ", column " + std::to_string(col);
}

}  // namespace

const Transform* CalibrationFile::find(std::string_view from, std::string_view to) const {
  for (const auto& t : transforms)
    if (t.from == from && t.to == to) return &t;
  return nullptr;
}

std::string CalibrationFile::list_transforms() const {
  if (transforms.empty()) return "none";
  std::string s;
  for (const auto& t : transforms) s += (s.empty() ? "" : ", ") + t.from + " -> " + t.to;
  return s;
}

Transform CalibrationFile::require(std::string_view from, std::string_view to) const {
  if (const Transform* t = find(from, to)) return *t;
  if (const Transform* t = find(to, from)) return t->inverse();
  throw CalibrationError(file, "/transforms",
                         "a transform from \"" + std::string(from) + "\" to \"" + std::string(to) +
                             "\" (or its inverse)",
                         "only: " + list_transforms());
}

Transform CalibrationFile::require_to(std::string_view to) const {
  const Transform* hit = nullptr;
  int n = 0;
  for (const auto& t : transforms)
    if (t.to == to) {
      hit = &t;
      ++n;
    }
  if (n != 1)
    throw CalibrationError(file, "/transforms",
                           "exactly one transform to \"" + std::string(to) + "\"",
                           std::to_string(n) + " (" + list_transforms() + ")");
  return *hit;
}

CalibrationFile parse_calibration(std::string_view text, const std::string& file) {
  const Reader r(file);
  njson root;
  try {
    root = njson::parse(text.begin(), text.end());
  } catch (const njson::parse_error& e) {
    std::string what = e.what();
    const auto pos = what.find("parse error");
    throw CalibrationError(file, "", "a JSON document",
                           "invalid JSON at " + line_col(text, e.byte > 0 ? e.byte - 1 : 0) + " (" +
                               (pos == std::string::npos ? what : what.substr(pos)) + ")");
  } catch (const std::exception& e) {
    // e.g. out_of_range for a number too large for a double
    throw CalibrationError(file, "", "a JSON document",
                           std::string("invalid JSON (") + e.what() + ")");
  }
  try {
    r.object(root, "", "a calibration file");
    r.only_keys(root, "",
                {"format", "version", "date", "units", "transforms", "carm", "fiducials"});
    CalibrationFile out;
    out.file = file;
    const njson& fmt = r.need(root, "", "format", "\"" + std::string(kFormat) + "\"");
    if (!fmt.is_string() || fmt.get<std::string>() != kFormat)
      r.fail("/format", "\"" + std::string(kFormat) + "\"", &fmt);
    const njson& ver = r.need(root, "", "version", "the integer 1");
    if (!ver.is_number_integer())
      r.fail("/version", "the integer " + std::to_string(kVersion), &ver);
    if (ver.get<std::int64_t>() != kVersion)
      r.fail(
          "/version",
          "version " + std::to_string(kVersion) +
              (ver.get<std::int64_t>() > kVersion ? " (the file is newer than this cathflow)" : ""),
          &ver);
    out.date = r.text(r.need(root, "", "date", "an ISO 8601 date \"YYYY-MM-DD\""), "/date",
                      "an ISO 8601 date \"YYYY-MM-DD\"");
    if (!valid_date(out.date))
      r.fail("/date", "an ISO 8601 date \"YYYY-MM-DD\" (optionally THH:MM[:SS][Z])", &root["date"]);
    if (const njson* d = r.get(root, "description")) out.description = d->get<std::string>();
    const Units units = read_units(r, root);
    out.length_unit = units.length;
    out.angle_unit = units.angle.empty() ? "deg" : units.angle;

    if (const njson* ts = r.get(root, "transforms")) {
      if (!ts->is_array()) r.fail("/transforms", "an array of transforms", ts);
      for (std::size_t i = 0; i < ts->size(); ++i) {
        const std::string p = "/transforms/" + std::to_string(i);
        Transform t = read_transform(r, units, (*ts)[i], p);
        for (std::size_t j = 0; j < out.transforms.size(); ++j) {
          const auto& o = out.transforms[j];
          if ((o.from == t.from && o.to == t.to) || (o.from == t.to && o.to == t.from))
            r.fail_text(p, "one transform per pair of frames",
                        "a second transform between \"" + t.from + "\" and \"" + t.to +
                            "\" (the first is " + out.transform_paths[j] + ")");
        }
        out.transforms.push_back(std::move(t));
        out.transform_paths.push_back(p);
      }
    }
    if (const njson* c = r.get(root, "carm")) out.carm = read_carm(r, units, *c);
    if (const njson* f = r.get(root, "fiducials")) out.fiducials = read_fiducials(r, units, *f);
    return out;
  } catch (const CalibrationError&) {
    throw;
  } catch (const std::exception& e) {
    // Anything unforeseen in the JSON library still comes out as a calibration error.
    throw CalibrationError(file, "", "a valid calibration file",
                           std::string("an error: ") + e.what());
  }
}

CalibrationFile read_calibration_file(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw CalibrationError(name, "", "an existing calibration file", "no such file");
  if (std::filesystem::is_directory(path, ec))
    throw CalibrationError(name, "", "a calibration file", "a folder");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw CalibrationError(name, "", "a readable calibration file", "a file that cannot be opened");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw CalibrationError(name, "", "a readable calibration file", "a read error");
  return parse_calibration(ss.str(), name);
}

}  // namespace cathflow::registration
