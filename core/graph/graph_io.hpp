// cathflow/core/graph/graph_io.hpp — graph files (DESIGN.md, "Graph files").
//
// Pretty-printed JSON with a stable key order ({format, version, nodes: [{id, type, params, ui}],
// links: [{from, to, policy?}]}); save -> load -> save is byte-identical; saving is atomic
// (temporary file, then rename). Files of an older version are upgraded by explicit registered
// steps (see graphs/CHANGES.md); a newer version is refused.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/graph/graph.hpp"

namespace cathflow {

struct LoadResult {
  Graph graph;
  std::vector<Problem> problems;  // file-level and structural problems (validate() adds more)
  int file_version = 0;           // version found in the file
  bool ok() const { return problems.empty(); }
};

/// Parses graph JSON text. `file` names the source in messages and sets the graph's base folder.
LoadResult graph_from_json_text(const std::string& text, const std::filesystem::path& file = {});
/// Reads a graph file. Never throws for bad content; I/O errors become problems.
LoadResult load_graph(const std::filesystem::path& file);
/// Loads and validates: the union of load problems and validate() problems.
LoadResult load_and_validate(const std::filesystem::path& file);

json graph_to_json(const Graph& g);
std::string graph_to_json_text(const Graph& g);  // pretty, 2 spaces, trailing newline
/// Atomic save; throws std::runtime_error naming the file on failure (the old file stays intact).
void save_graph(const Graph& g, const std::filesystem::path& file);

/// Writes text to a file atomically (temporary file in the same folder, fsync, rename).
void write_file_atomic(const std::filesystem::path& file, const std::string& contents);

/// An upgrade step from `from_version` to from_version + 1, applied to the raw JSON.
struct UpgradeStep {
  int from_version;
  std::string description;
  std::function<void(json&)> apply;
};
const std::vector<UpgradeStep>& graph_upgrade_steps();

}  // namespace cathflow
