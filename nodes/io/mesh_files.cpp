// nodes/io/mesh_files.cpp — mesh files and mesh-series folders (see the header). Legacy VTK is
// written and parsed here; PLY/OBJ/STL/OFF go through CGAL (mesh_files_cgal.cpp).
#include "nodes/io/mesh_files.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "core/graph/graph_io.hpp"
#include "core/sys/format.hpp"

namespace cathflow::io {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

MeshFormat mesh_format_from_string(const std::string& s0) {
  std::string s = s0;
  std::transform(s.begin(), s.end(), s.begin(), ::tolower);
  if (!s.empty() && s[0] == '.') s.erase(0, 1);
  if (s == "ply") return MeshFormat::Ply;
  if (s == "obj") return MeshFormat::Obj;
  if (s == "stl") return MeshFormat::Stl;
  if (s == "off") return MeshFormat::Off;
  if (s == "vtk") return MeshFormat::Vtk;
  throw std::invalid_argument("mesh format '" + s0 + "': expected ply, obj, stl, off or vtk");
}

std::string to_string(MeshFormat f) {
  switch (f) {
    case MeshFormat::Ply:
      return "ply";
    case MeshFormat::Obj:
      return "obj";
    case MeshFormat::Stl:
      return "stl";
    case MeshFormat::Off:
      return "off";
    case MeshFormat::Vtk:
      return "vtk";
  }
  return "?";
}

MeshFormat mesh_format_of(const fs::path& file) {
  try {
    return mesh_format_from_string(file.extension().string());
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("mesh file " + file.string() + ": unknown extension '" +
                                file.extension().string() +
                                "' (expected .ply, .obj, .stl, .off or .vtk)");
  }
}

namespace {

std::atomic<unsigned> g_tmp_counter{0};

fs::path temp_beside(const fs::path& target) {
  return target.parent_path() /
         ("." + target.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
          std::to_string(g_tmp_counter++) + target.extension().string());
}

void check_mesh(const Mesh& m, const fs::path& file) {
  const std::size_t n = m.vertices.size();
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    for (std::uint32_t c : m.triangles[t])
      if (c >= n)
        throw std::runtime_error("cannot write " + file.string() + ": triangle " +
                                 std::to_string(t) + " refers to vertex " + std::to_string(c) +
                                 " but the mesh has " + std::to_string(n) + " vertices");
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(m.vertices[i].x) || !std::isfinite(m.vertices[i].y) ||
        !std::isfinite(m.vertices[i].z))
      throw std::runtime_error("cannot write " + file.string() + ": vertex " + std::to_string(i) +
                               " is not finite");
}

// ---- legacy VTK -----------------------------------------------------------------------------

template <class T>
void put_be(std::string& out, T v) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  for (int i = static_cast<int>(sizeof(T)) - 1; i >= 0; --i) out.push_back(static_cast<char>(b[i]));
}

template <class T>
T get_be(const unsigned char* p) {
  unsigned char b[sizeof(T)];
  for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = p[sizeof(T) - 1 - i];
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

std::string vtk_text(const Mesh& m, bool binary) {
  std::string o = "# vtk DataFile Version 3.0\n";
  char title[200];
  std::snprintf(title, sizeof title, "cathflow mesh phase %d of %d trigger %.6g ms frame %s\n",
                m.phase_index, m.phase_count, m.trigger_time_ms, m.frame.substr(0, 60).c_str());
  o += title;
  o += binary ? "BINARY\n" : "ASCII\n";
  o += "DATASET POLYDATA\n";
  o += "POINTS " + std::to_string(m.vertices.size()) + " double\n";
  if (binary) {
    for (const auto& v : m.vertices) {
      put_be(o, v.x);
      put_be(o, v.y);
      put_be(o, v.z);
    }
    o += "\n";
  } else {
    char b[96];
    for (const auto& v : m.vertices) {
      std::snprintf(b, sizeof b, "%.17g %.17g %.17g\n", v.x, v.y, v.z);
      o += b;
    }
  }
  o += "POLYGONS " + std::to_string(m.triangles.size()) + " " +
       std::to_string(4 * m.triangles.size()) + "\n";
  if (binary) {
    for (const auto& t : m.triangles) {
      put_be<std::int32_t>(o, 3);
      for (std::uint32_t c : t) put_be<std::int32_t>(o, static_cast<std::int32_t>(c));
    }
    o += "\n";
  } else {
    for (const auto& t : m.triangles)
      o += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) +
           "\n";
  }
  return o;
}

Mesh vtk_parse(const std::string& data, const fs::path& file) {
  auto fail = [&](const std::string& why) -> Mesh {
    throw std::runtime_error("cannot read VTK file " + file.string() + ": " + why);
  };
  std::size_t pos = 0;
  auto line = [&]() {
    const std::size_t e = data.find('\n', pos);
    std::string l = data.substr(pos, e == std::string::npos ? std::string::npos : e - pos);
    pos = e == std::string::npos ? data.size() : e + 1;
    if (!l.empty() && l.back() == '\r') l.pop_back();
    return l;
  };
  if (line().rfind("# vtk DataFile", 0) != 0) return fail("missing '# vtk DataFile' header");
  line();  // title
  const std::string enc = line();
  const bool binary = enc.rfind("BINARY", 0) == 0;
  if (!binary && enc.rfind("ASCII", 0) != 0)
    return fail("expected ASCII or BINARY, found '" + enc + "'");
  std::string l;
  do l = line();
  while (l.empty() && pos < data.size());
  if (l.rfind("DATASET POLYDATA", 0) != 0)
    return fail("expected 'DATASET POLYDATA', found '" + l + "'");
  Mesh m;
  bool have_points = false;
  while (pos < data.size()) {
    l = line();
    if (l.empty()) continue;
    std::istringstream hs(l);
    std::string key;
    hs >> key;
    if (key == "POINTS") {
      std::size_t n = 0;
      std::string type;
      hs >> n >> type;
      if (!hs || (type != "float" && type != "double")) return fail("bad POINTS line '" + l + "'");
      m.vertices.resize(n);
      if (binary) {
        const std::size_t w = type == "float" ? 4 : 8;
        if (pos + n * 3 * w > data.size()) return fail("POINTS data is truncated");
        const auto* p = reinterpret_cast<const unsigned char*>(data.data() + pos);
        for (std::size_t i = 0; i < n; ++i)
          for (int c = 0; c < 3; ++c) {
            const unsigned char* q = p + (i * 3 + static_cast<std::size_t>(c)) * w;
            m.vertices[i][static_cast<std::size_t>(c)] =
                w == 4 ? double(get_be<float>(q)) : get_be<double>(q);
          }
        pos += n * 3 * w;
      } else {
        std::istringstream ds(data.substr(pos));
        for (std::size_t i = 0; i < n; ++i)
          if (!(ds >> m.vertices[i].x >> m.vertices[i].y >> m.vertices[i].z))
            return fail("POINTS data is truncated");
        pos += static_cast<std::size_t>(ds.tellg());
      }
      have_points = true;
    } else if (key == "POLYGONS" || key == "TRIANGLE_STRIPS") {
      if (key == "TRIANGLE_STRIPS") return fail("TRIANGLE_STRIPS are not supported");
      std::size_t nc = 0, size = 0;
      hs >> nc >> size;
      if (!hs) return fail("bad POLYGONS line '" + l + "'");
      std::vector<std::int64_t> vals(size);
      if (binary) {
        if (pos + size * 4 > data.size()) return fail("POLYGONS data is truncated");
        const auto* p = reinterpret_cast<const unsigned char*>(data.data() + pos);
        for (std::size_t i = 0; i < size; ++i) vals[i] = get_be<std::int32_t>(p + 4 * i);
        pos += size * 4;
      } else {
        std::istringstream ds(data.substr(pos));
        for (std::size_t i = 0; i < size; ++i)
          if (!(ds >> vals[i])) return fail("POLYGONS data is truncated");
        pos += static_cast<std::size_t>(ds.tellg());
      }
      std::size_t k = 0;
      for (std::size_t c = 0; c < nc; ++c) {
        if (k >= size) return fail("POLYGONS data is shorter than its cell count");
        const std::int64_t cnt = vals[k++];
        if (cnt < 3 || k + static_cast<std::size_t>(cnt) > size)
          return fail("polygon " + std::to_string(c) + " is malformed");
        for (std::int64_t q = 0; q < cnt; ++q)
          if (vals[k + static_cast<std::size_t>(q)] < 0 ||
              vals[k + static_cast<std::size_t>(q)] >= static_cast<std::int64_t>(m.vertices.size()))
            return fail("polygon " + std::to_string(c) + " refers to a missing vertex");
        for (std::int64_t q = 1; q + 1 < cnt; ++q)
          m.triangles.push_back(
              {static_cast<std::uint32_t>(vals[k]),
               static_cast<std::uint32_t>(vals[k + static_cast<std::size_t>(q)]),
               static_cast<std::uint32_t>(vals[k + static_cast<std::size_t>(q) + 1])});
        k += static_cast<std::size_t>(cnt);
      }
      break;
    } else if (key == "POINT_DATA" || key == "CELL_DATA") {
      break;
    } else if (key == "VERTICES" || key == "LINES") {
      return fail(key + " cells are not supported (a triangle surface is expected)");
    } else {
      return fail("unexpected line '" + l + "'");
    }
  }
  if (!have_points) return fail("no POINTS section");
  return m;
}

std::string read_all(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + file.string());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

void write_mesh(const fs::path& file, const Mesh& mesh, bool binary) {
  const MeshFormat f = mesh_format_of(file);
  check_mesh(mesh, file);
  std::error_code ec;
  if (!file.parent_path().empty()) fs::create_directories(file.parent_path(), ec);
  const fs::path tmp = temp_beside(file);
  bool ok = false;
  std::string why;
  if (f == MeshFormat::Vtk) {
    try {
      write_file_atomic(file, vtk_text(mesh, binary));
      return;
    } catch (const std::exception& e) {
      throw std::runtime_error("cannot write mesh " + file.string() + ": " + e.what());
    }
  }
  errno = 0;
  try {
    ok = detail::cgal_write(tmp.string(), mesh, binary);
  } catch (const std::exception& e) {
    why = e.what();
  }
  // The stream only says it failed; the system's reason (disk full, file too large, read-only
  // folder) is in errno.
  if (!ok && why.empty() && errno != 0) why = std::strerror(errno);
  if (ok) {
    fs::rename(tmp, file, ec);
    if (!ec) return;
    why = ec.message();
  }
  fs::remove(tmp, ec);
  throw std::runtime_error("cannot write mesh " + file.string() + (why.empty() ? "" : ": " + why));
}

Mesh read_mesh(const fs::path& file) {
  const MeshFormat f = mesh_format_of(file);
  if (!fs::exists(file)) throw std::runtime_error("mesh file " + file.string() + " does not exist");
  if (f == MeshFormat::Vtk) {
    Mesh m = vtk_parse(read_all(file), file);
    // The title line carries the phase metadata this writer put there.
    const std::string head = read_all(file).substr(0, 400);
    const auto p = head.find('\n');
    if (p != std::string::npos) {
      const auto q = head.find('\n', p + 1);
      std::string title = head.substr(p + 1, q - p - 1);
      int pi = 0, pc = 0;
      double tt = 0;
      char frame[64] = {};
      if (std::sscanf(title.c_str(), "cathflow mesh phase %d of %d trigger %lf ms frame %63s", &pi,
                      &pc, &tt, frame) == 4) {
        m.phase_index = pi;
        m.phase_count = pc;
        m.trigger_time_ms = tt;
        m.frame = frame;
      }
    }
    return m;
  }
  Mesh m;
  std::string why;
  bool ok = false;
  try {
    ok = detail::cgal_read(file.string(), m, why);
  } catch (const std::exception& e) {
    why = e.what();
  }
  if (!ok)
    throw std::runtime_error("cannot read mesh " + file.string() + " as " + to_string(f) + ": " +
                             why);
  return m;
}

void write_mesh_series(const fs::path& folder, const MeshSeries& s, MeshFormat format,
                       bool binary) {
  if (s.phases.empty())
    throw std::runtime_error("cannot write mesh series " + folder.string() + ": it has no phases");
  if (!s.trigger_times_ms.empty() && s.trigger_times_ms.size() != s.phases.size())
    throw std::runtime_error("cannot write mesh series " + folder.string() + ": " +
                             std::to_string(s.phases.size()) + " meshes but " +
                             std::to_string(s.trigger_times_ms.size()) + " trigger times");
  std::error_code ec;
  const fs::path parent = folder.parent_path().empty() ? fs::path(".") : folder.parent_path();
  fs::create_directories(parent, ec);
  const std::string tag = std::to_string(::getpid()) + "-" + std::to_string(g_tmp_counter++);
  const fs::path tmp = parent / ("." + folder.filename().string() + ".tmp-" + tag);
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec) throw std::runtime_error("cannot create " + tmp.string() + ": " + ec.message());
  try {
    ojson j;
    j["format"] = "cathflow-mesh-series";
    j["version"] = 1;
    j["frame"] = s.phases.front() ? s.phases.front()->frame : "patient";
    j["nominal_interval_ms"] = s.nominal_interval_ms;
    j["mesh_format"] = to_string(format);
    ojson ph = ojson::array();
    for (std::size_t i = 0; i < s.phases.size(); ++i) {
      if (!s.phases[i]) throw std::runtime_error("phase " + std::to_string(i) + " has no mesh");
      const Mesh& m = *s.phases[i];
      char name[64];
      std::snprintf(name, sizeof name, "phase_%02zu.%s", i, to_string(format).c_str());
      write_mesh(tmp / name, m, binary);
      const double t = s.trigger_times_ms.empty() ? m.trigger_time_ms : s.trigger_times_ms[i];
      ph.push_back(ojson{{"index", i},
                         {"trigger_time_ms", t},
                         {"file", name},
                         {"triangles", m.triangles.size()},
                         {"vertices", m.vertices.size()},
                         {"volume_ml", enclosed_volume_mm3(m) / 1000.0}});
    }
    j["phases"] = ph;
    write_file_atomic(tmp / "series.json", j.dump(2) + "\n");
    const fs::path old = parent / ("." + folder.filename().string() + ".old-" + tag);
    if (fs::exists(folder)) fs::rename(folder, old);
    fs::rename(tmp, folder);
    fs::remove_all(old, ec);
  } catch (const std::exception& e) {
    fs::remove_all(tmp, ec);
    throw std::runtime_error("cannot write mesh series " + folder.string() + ": " + e.what());
  }
}

MeshSeries read_mesh_series(const fs::path& folder) {
  const fs::path jf = folder / "series.json";
  if (!fs::exists(jf))
    throw std::runtime_error("mesh series " + folder.string() + ": missing series.json");
  ojson j;
  try {
    j = ojson::parse(read_all(jf));
  } catch (const std::exception& e) {
    throw std::runtime_error(jf.string() + ": not valid JSON: " + e.what());
  }
  auto bad = [&](const std::string& why) { return std::runtime_error(jf.string() + ": " + why); };
  if (j.value("format", "") != "cathflow-mesh-series")
    throw bad("expected format 'cathflow-mesh-series'");
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int>() != 1)
    throw bad("expected version 1, found " +
              (j.contains("version") ? j["version"].dump() : "none"));
  if (!j.contains("phases") || !j["phases"].is_array() || j["phases"].empty())
    throw bad("expected a non-empty 'phases' array");
  MeshSeries s;
  s.nominal_interval_ms = j.value("nominal_interval_ms", 0.0);
  const std::string frame = j.value("frame", "patient");
  const auto& ph = j["phases"];
  for (std::size_t i = 0; i < ph.size(); ++i) {
    const auto& e = ph[i];
    const std::string w = "phases[" + std::to_string(i) + "]";
    if (!e.is_object() || !e.contains("file") || !e["file"].is_string() ||
        !e.contains("trigger_time_ms") || !e["trigger_time_ms"].is_number())
      throw bad(w + ": expected an object with 'file' (string) and 'trigger_time_ms' (number)");
    const std::string name = e["file"].get<std::string>();
    if (name.find('/') != std::string::npos || name.find("..") != std::string::npos)
      throw bad(w + ".file: expected a plain file name, found '" + name + "'");
    auto m = std::make_shared<Mesh>(read_mesh(folder / name));
    if (e.contains("triangles") && e["triangles"].is_number_integer() &&
        e["triangles"].get<std::size_t>() != m->triangles.size())
      throw bad(w + ": series.json says " + e["triangles"].dump() + " triangles but " + name +
                " has " + std::to_string(m->triangles.size()));
    m->phase_index = static_cast<int>(i);
    m->phase_count = static_cast<int>(ph.size());
    m->trigger_time_ms = e["trigger_time_ms"].get<double>();
    m->frame = frame;
    s.trigger_times_ms.push_back(m->trigger_time_ms);
    s.phases.push_back(std::move(m));
  }
  for (std::size_t i = 1; i < s.trigger_times_ms.size(); ++i)
    if (!(s.trigger_times_ms[i] > s.trigger_times_ms[i - 1]))
      throw bad("trigger times must ascend: phase " + std::to_string(i) + " has " +
                num(s.trigger_times_ms[i]) + " ms after " + num(s.trigger_times_ms[i - 1]) + " ms");
  return s;
}

}  // namespace cathflow::io
