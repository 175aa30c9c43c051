// nodes/meshing/collect_series_node.cpp — meshing.CollectSeries: gathers one mesh per phase
// into a MeshSeries once the whole set has arrived, whatever order phases finished in.
#include <algorithm>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/graph/node.hpp"
#include "core/sys/format.hpp"
#include "core/types/mesh.hpp"

namespace cathflow::meshing {
namespace {

class CollectSeries final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("meshing.CollectSeries",
                    "Gathers the per-phase meshes of one set (e.g. the 20 phases of a cine "
                    "series) into a MeshSeries ordered by phase, with each phase's trigger time "
                    "and the acquisition's RR interval. Fires once per complete set.")
        .collect_input("meshes", "Mesh", "one mesh per phase, as a set (any arrival order)")
        .output("series", "MeshSeries", "the meshes ordered by phase index, with trigger times");
  }
  void process(Context& ctx) override {
    const auto set = ctx.input_set("meshes");
    std::vector<std::shared_ptr<const Mesh>> meshes;
    for (const Message& m : set) meshes.push_back(m.as<Mesh>());
    if (meshes.empty()) throw std::runtime_error("input 'meshes': the set is empty");
    std::stable_sort(meshes.begin(), meshes.end(),
                     [](const auto& a, const auto& b) { return a->phase_index < b->phase_index; });
    auto series = std::make_shared<MeshSeries>();
    for (std::size_t n = 0; n < meshes.size(); ++n) {
      const Mesh& m = *meshes[n];
      if (n > 0 && m.phase_index == meshes[n - 1]->phase_index)
        throw std::runtime_error("input 'meshes': two meshes of phase " +
                                 std::to_string(m.phase_index));
      if (n > 0 && m.trigger_time_ms < series->trigger_times_ms.back())
        throw std::runtime_error("input 'meshes': phase " + std::to_string(m.phase_index) +
                                 " has trigger time " + num(m.trigger_time_ms) +
                                 " ms, before phase " + std::to_string(meshes[n - 1]->phase_index) +
                                 "'s " + num(series->trigger_times_ms.back()) +
                                 " ms; expected ascending trigger times");
      if (m.triangles.empty())
        throw std::runtime_error("input 'meshes': phase " + std::to_string(m.phase_index) +
                                 " has no triangle");
      series->phases.push_back(meshes[n]);
      series->trigger_times_ms.push_back(m.trigger_time_ms);
      if (m.nominal_interval_ms > 0) series->nominal_interval_ms = m.nominal_interval_ms;
    }
    ctx.info(std::to_string(meshes.size()) + " phases, trigger times " +
             num(series->trigger_times_ms.front()) + " .. " + num(series->trigger_times_ms.back()) +
             " ms");
    ctx.emit<MeshSeries>("series", std::move(series));
  }
};
CATHFLOW_REGISTER_NODE(CollectSeries);

}  // namespace
}  // namespace cathflow::meshing
