// nodes/registration/chain.hpp — composing the registration chain (image -> patient -> tables ->
// C-arm -> pixels) with frame checks, as a plain function the Compose node, tests and benchmarks
// share.
#pragma once

#include <string>
#include <vector>

#include "core/types/geometry.hpp"

namespace cathflow::registration {

/// One transform of a chain and how to name it in messages (e.g. "input t2 (from node 'table')").
struct ChainLink {
  std::string label;
  Transform transform;
};

/// Composes `links` in order (the first is applied first). Throws std::invalid_argument naming
/// both links and both frames when one link's target frame is not the next one's source frame.
/// An empty chain is an error too.
Transform compose_chain(const std::vector<ChainLink>& links);

/// Composes `links` and then the projection: the result maps links.front().from to pixels.
/// With no links it returns the projection unchanged. Frame mismatches throw as above.
Projection compose_chain(const std::vector<ChainLink>& links, const Projection& projection,
                         const std::string& projection_label = "the projection");

}  // namespace cathflow::registration
