// nodes/io/mesh_files.hpp — triangle mesh files and mesh-series folders.
//
// Formats: PLY, OBJ, STL and OFF through CGAL's polygon-soup I/O (mesh_files_cgal.cpp, the only
// CGAL translation unit of this folder), and legacy VTK POLYDATA (ASCII or binary), written and
// read here. Every write is atomic: a temporary file in the same folder, then a rename; a mesh
// series is built in a temporary folder and renamed into place, so a failed write leaves no
// half-written output. A mesh series folder holds one file per phase and `series.json`:
//   {"format": "cathflow-mesh-series", "version": 1, "frame": "patient",
//    "nominal_interval_ms": ..., "phases": [{"index", "trigger_time_ms", "file", "triangles",
//    "volume_ml"}, ...]}
#pragma once

#include <filesystem>
#include <string>

#include "core/types/mesh.hpp"

namespace cathflow::io {

enum class MeshFormat { Ply, Obj, Stl, Off, Vtk };

/// "ply", "obj", "stl", "off", "vtk"; throws std::invalid_argument naming the value otherwise.
MeshFormat mesh_format_from_string(const std::string& s);
std::string to_string(MeshFormat f);
/// The format of a file name's extension; throws std::invalid_argument naming the file otherwise.
MeshFormat mesh_format_of(const std::filesystem::path& file);

/// Writes a mesh; `binary` selects binary PLY/STL/VTK (OBJ and OFF are always text).
/// Throws std::runtime_error naming the file on failure (nothing is left behind).
void write_mesh(const std::filesystem::path& file, const Mesh& mesh, bool binary = true);
/// Reads a triangle mesh (polygons with more than 3 corners are fan-triangulated).
Mesh read_mesh(const std::filesystem::path& file);

/// Writes `folder` (one file per phase, `phase_NN.<ext>`, plus series.json) atomically.
void write_mesh_series(const std::filesystem::path& folder, const MeshSeries& series,
                       MeshFormat format, bool binary = true);
/// Reads a folder written by write_mesh_series; checks series.json against the files.
MeshSeries read_mesh_series(const std::filesystem::path& folder);

namespace detail {
// CGAL part (mesh_files_cgal.cpp).
bool cgal_write(const std::string& file, const Mesh& mesh, bool binary);
bool cgal_read(const std::string& file, Mesh& mesh, std::string& why);
}  // namespace detail

}  // namespace cathflow::io
