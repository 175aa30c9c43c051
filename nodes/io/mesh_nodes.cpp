// nodes/io/mesh_nodes.cpp — `io.MeshWriter`, `io.MeshSeriesWriter`, `io.MeshSeriesReader`: mesh
// files (PLY, OBJ, STL, OFF through CGAL; legacy VTK) and mesh-series folders (mesh_files.hpp).
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>

#include "core/graph/node.hpp"
#include "core/types/mesh.hpp"
#include "nodes/io/mesh_files.hpp"

namespace cathflow::io {
namespace {

namespace fs = std::filesystem;

// Output paths: relative ones go into the run's --out folder when there is one, otherwise they
// resolve against the graph file's folder (as every path param does).
fs::path output_path(const Params& p, const Context& ctx, const char* name) {
  const json& raw = p.raw(name);
  const fs::path given = raw.is_string() ? fs::path(raw.get<std::string>()) : fs::path();
  if (given.is_relative() && !ctx.out_dir().empty()) return ctx.out_dir() / given;
  return p.get_path(name);
}

std::string replace_all(std::string s, const std::string& what, const std::string& with) {
  for (std::size_t pos = 0; (pos = s.find(what, pos)) != std::string::npos; pos += with.size())
    s.replace(pos, what.size(), with);
  return s;
}

const std::string kRelDoc =
    "; a relative path goes into the run's --out folder (or, without --out, beside the graph file)";

class MeshWriter final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "io.MeshWriter",
               "Writes each mesh it receives to a file: PLY, OBJ, STL, OFF (CGAL I/O) or legacy "
               "VTK, chosen by the extension. Writes are atomic (temporary file, then rename). "
               "With several meshes (e.g. one per phase) put {phase} or {seq} in the path.")
        .input("mesh", "Mesh", "the mesh to write (vertices in mm, in the mesh's frame)")
        .param(ParamDecl::string("path", "mesh_{phase}.ply",
                                 "output file; {phase} becomes the 2-digit phase index, {seq} the "
                                 "message sequence number; extension .ply .obj .stl .off or .vtk" +
                                     kRelDoc))
        .param(
            ParamDecl::boolean("binary", true,
                               "binary PLY / STL / VTK (OBJ and OFF are always text); STL stores "
                               "32-bit floats"));
  }
  void configure(const Params& p) override {
    params_ = p;
    binary_ = p.get_bool("binary");
    const json& raw = p.raw("path");
    if (!raw.is_string() || raw.get<std::string>().empty())
      throw std::invalid_argument(
          "io.MeshWriter: param 'path': expected a file name, found an empty one");
    mesh_format_of(raw.get<std::string>());  // fails early on an unknown extension
  }
  void process(Context& ctx) override {
    const auto mesh = ctx.in<Mesh>("mesh");
    const Message& m = ctx.input("mesh");
    char phase[16];
    std::snprintf(phase, sizeof phase, "%02d", mesh->phase_index);
    fs::path path = output_path(params_, ctx, "path");
    path =
        replace_all(replace_all(path.string(), "{phase}", phase), "{seq}", std::to_string(m.seq));
    if (auto [it, fresh] = written_.emplace(path.string(), m.seq); !fresh)
      throw std::runtime_error("io.MeshWriter: two meshes (seq " + std::to_string(it->second) +
                               " and " + std::to_string(m.seq) + ") would both be written to " +
                               path.string() + "; put {phase} or {seq} in param 'path'");
    write_mesh(path, *mesh, binary_);
  }

 private:
  Params params_;
  bool binary_ = true;
  std::map<std::string, std::uint64_t> written_;
};
CATHFLOW_REGISTER_NODE(MeshWriter);

class MeshSeriesWriter final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "io.MeshSeriesWriter",
               "Writes a mesh series as a folder: one file per phase (phase_NN.<format>) and "
               "series.json (per phase: index, trigger time ms, file, triangle count, volume "
               "ml). Built in a temporary folder and renamed into place: a failed run leaves no "
               "half-written series.")
        .input("series", "MeshSeries", "one mesh per cardiac phase")
        .param(ParamDecl::string("folder", "meshes", "output folder" + kRelDoc))
        .param(ParamDecl::choice("format", "ply", {"ply", "obj", "stl", "off", "vtk"},
                                 "file format of the phase meshes"))
        .param(ParamDecl::boolean("binary", true,
                                  "binary PLY / STL / VTK (OBJ and OFF are always text)"));
  }
  void configure(const Params& p) override {
    params_ = p;
    format_ = mesh_format_from_string(p.get_enum("format"));
    binary_ = p.get_bool("binary");
    const json& raw = p.raw("folder");
    if (!raw.is_string() || raw.get<std::string>().empty())
      throw std::invalid_argument(
          "io.MeshSeriesWriter: param 'folder': expected a folder, found an empty one");
  }
  void process(Context& ctx) override {
    write_mesh_series(output_path(params_, ctx, "folder"), *ctx.in<MeshSeries>("series"), format_,
                      binary_);
  }

 private:
  Params params_;
  MeshFormat format_ = MeshFormat::Ply;
  bool binary_ = true;
};
CATHFLOW_REGISTER_NODE(MeshSeriesWriter);

class MeshSeriesReader final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "io.MeshSeriesReader",
               "Reads a mesh-series folder written by io.MeshSeriesWriter (series.json plus one "
               "file per phase) and emits it whole, and each phase's mesh as one set.")
        .source()
        .output("series", "MeshSeries", "the whole series, once")
        .output("mesh", "Mesh", "each phase's mesh (set index = phase)")
        .param(ParamDecl::path("folder", "", "the series folder (holding series.json)"));
  }
  void configure(const Params& p) override {
    folder_ = p.get_path("folder");
    if (folder_.empty())
      throw std::invalid_argument(
          "io.MeshSeriesReader: param 'folder': expected a folder, found an empty path");
  }
  bool generate(Context& ctx) override {
    const auto s = std::make_shared<const MeshSeries>(read_mesh_series(folder_));
    const std::uint64_t set_id = std::hash<std::string>{}(ctx.node_id() + "|" + folder_.string());
    const int n = static_cast<int>(s->phases.size());
    EmitMeta meta;
    meta.timestamp_ns = ctx.now_ns();
    meta.seq = 0;
    ctx.emit("series", s, meta);
    for (int i = 0; i < n; ++i) {
      EmitMeta mm;
      mm.timestamp_ns = ctx.now_ns();
      mm.seq = static_cast<std::uint64_t>(i);
      mm.set = SetInfo{set_id, i, n};
      ctx.emit("mesh", s->phases[static_cast<std::size_t>(i)], mm);
    }
    return false;
  }

 private:
  fs::path folder_;
};
CATHFLOW_REGISTER_NODE(MeshSeriesReader);

}  // namespace
}  // namespace cathflow::io
