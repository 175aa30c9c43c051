// Chain composition with frame checks (see chain.hpp).
#include "nodes/registration/chain.hpp"

#include <stdexcept>

namespace cathflow::registration {

namespace {
std::string maps(const Transform& t) {
  return "maps '" + t.from + "' -> '" + t.to + "'";
}
}  // namespace

Transform compose_chain(const std::vector<ChainLink>& links) {
  if (links.empty()) throw std::invalid_argument("cannot compose an empty chain of transforms");
  Transform acc = links.front().transform;
  for (std::size_t i = 1; i < links.size(); ++i) {
    const auto& prev = links[i - 1];
    const auto& next = links[i];
    if (next.transform.from != acc.to)
      throw std::invalid_argument("frame mismatch in the chain: " + next.label + " (" +
                                  maps(next.transform) + ") cannot follow " + prev.label + " (" +
                                  maps(prev.transform) + "): expected a transform from '" + acc.to +
                                  "', found one from '" + next.transform.from + "'");
    acc = compose(acc, next.transform);
  }
  return acc;
}

Projection compose_chain(const std::vector<ChainLink>& links, const Projection& projection,
                         const std::string& projection_label) {
  if (links.empty()) return projection;
  const Transform t = compose_chain(links);
  if (t.to != projection.from)
    throw std::invalid_argument(
        "frame mismatch in the chain: " + projection_label + " (from '" + projection.from +
        "' to pixels) cannot follow " + links.back().label + " (" + maps(links.back().transform) +
        "): expected a projection from '" + t.to + "', found one from '" + projection.from + "'");
  return compose(t, projection);
}

}  // namespace cathflow::registration
