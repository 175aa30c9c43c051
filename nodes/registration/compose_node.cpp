// registration.Compose — composes the registration chain (image -> patient -> tables -> C-arm)
// with frame checks and emits the combined Projection to X-ray pixels.
#include <memory>
#include <optional>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "nodes/registration/chain.hpp"

namespace cathflow::registration {
namespace {

constexpr int kSlots = 6;

class Compose final : public Node {
 public:
  static NodeDecl declare() {
    NodeDecl d(
        "registration.Compose",
        "Composes up to six transforms, t1 applied first, then the projection, into one "
        "Projection from t1's source frame (e.g. 'mri_image' or 'patient') to detector pixels, "
        "and emits the composed transform too. Connect t1, t2 ... without gaps. Frame names must "
        "chain: each transform's target frame must be the next one's source frame and the last "
        "one's target the projection's frame; a mismatch fails the node with a message naming "
        "both inputs and both frames. All inputs are sample-and-hold: once the chain is "
        "complete, every new value on any input (a tracked pose, say) re-emits it with the held "
        "values of the others, stamped with the newest input's time. With links = 0 (auto) the "
        "node waits until the held transforms chain from t1 to the projection's frame, t1 at "
        "least (a mismatch between two held neighbours fails at once; a chain that never reaches "
        "the "
        "projection's frame fails when the run ends); with links = N it waits for t1..tN.");
    // The builders modify `d` in place (and return it as an rvalue for chaining).
    std::move(d).input(InputDecl{"projection", "Projection",
                                 "the C-arm projection (registration.CArmProjection), last in "
                                 "the chain",
                                 InputPolicy::Latest});
    for (int i = 1; i <= kSlots; ++i)
      std::move(d).optional_input(
          "t" + std::to_string(i), "Transform",
          "link " + std::to_string(i) + " of the chain" + (i == 1 ? " (applied first)" : ""),
          InputPolicy::Latest);
    return std::move(d)
        .output("projection", "Projection", "the composed projection from t1's frame to pixels")
        .output("transform", "Transform",
                "the composed transforms t1 ... (from t1's source frame to the projection's "
                "frame); not emitted for a chain of no transforms")
        .param(ParamDecl::integer("links", 0,
                                  "number of connected transform inputs t1..tN to wait for; 0 = "
                                  "auto (wait until the held transforms chain up to the "
                                  "projection's frame)")
                   .range(0, kSlots))
        .param(ParamDecl::string("expect_from", "",
                                 "if set, the frame the composed projection must start from (e.g. "
                                 "'mri_image'); empty = any"));
  }

  void configure(const Params& p) override {
    links_ = static_cast<int>(p.get_int("links"));
    expect_from_ = p.get_string("expect_from");
  }

  void process(Context& ctx) override {
    const Message& pm = ctx.input("projection");
    const auto proj = pm.as<Projection>();
    const Message* newest = &pm;
    std::vector<ChainLink> links;
    std::vector<int> held;  // indices of the t inputs holding a value
    for (int i = 1; i <= kSlots; ++i) {
      const std::string name = "t" + std::to_string(i);
      const Message& m = ctx.input(name);
      if (m.empty()) continue;
      held.push_back(i);
      if (m.timestamp_ns > newest->timestamp_ns) newest = &m;
      links.push_back(
          {"input " + name + " (from node '" + std::string(m.source) + "')", *m.as<Transform>()});
    }
    const std::string proj_label = "input projection (from node '" + std::string(pm.source) + "')";

    if (links_ > 0) {
      if (!held.empty() && held.back() > links_)
        fail(ctx, "input t" + std::to_string(held.back()) + " has a value but param links is " +
                      std::to_string(links_) + "; set links to the number of connected inputs");
      if (static_cast<int>(held.size()) < links_) {
        pending_ = "waiting for input t" + std::to_string(first_missing(held)) +
                   " (param links is " + std::to_string(links_) + ")";
        return;
      }
    } else {
      // Auto: the held inputs must be t1..tk; a gap means a lower link has not arrived yet.
      // Nothing held: t1 may still be coming (a projection alone would be in the wrong frame).
      if (held.empty()) {
        pending_ = "no transform input has a value yet (connect t1, t2 ... or set links)";
        return;
      }
      if (held.back() != static_cast<int>(held.size())) {
        pending_ = "waiting for input t" + std::to_string(first_missing(held)) +
                   " (inputs t1.. must be connected without gaps)";
        return;
      }
      // A mismatch between two held neighbours is definite.
      for (std::size_t i = 1; i < links.size(); ++i)
        if (links[i].transform.from != links[i - 1].transform.to)
          compose_or_fail(ctx, links, *proj, proj_label);
      // The end not reaching the projection's frame may only mean a later link is still to come.
      const std::string end = links.back().transform.to;
      if (end != proj->from && static_cast<int>(links.size()) < kSlots) {
        pending_ = "the held chain ends at frame '" + end + "' (" + links.back().label +
                   ") but the projection (" + proj_label + ") starts from '" + proj->from +
                   "': waiting for the next link; if none comes, the frames do not chain";
        return;
      }
    }
    Projection out = compose_or_fail(ctx, links, *proj, proj_label);
    if (!expect_from_.empty() && out.from != expect_from_)
      fail(ctx, "param expect_from: expected the chain to start from '" + expect_from_ +
                    "', found '" + out.from + "'");
    pending_.clear();
    emitted_ = true;
    EmitMeta meta;
    meta.timestamp_ns = newest->timestamp_ns;
    meta.seq = newest->seq;
    meta.set = newest->set;
    ctx.emit("projection", std::make_shared<const Projection>(std::move(out)), meta);
    if (!links.empty())
      ctx.emit("transform", std::make_shared<const Transform>(compose_chain(links)), meta);
  }

  void finish(Context& ctx) override {
    if (!emitted_ && !pending_.empty()) fail(ctx, "never emitted a projection: " + pending_);
  }

 private:
  static int first_missing(const std::vector<int>& held) {
    int k = 1;
    for (int h : held) {
      if (h != k) break;
      ++k;
    }
    return k;
  }
  [[noreturn]] static void fail(Context& ctx, const std::string& what) {
    throw std::invalid_argument("node '" + ctx.node_id() + "': " + what);
  }
  static Projection compose_or_fail(Context& ctx, const std::vector<ChainLink>& links,
                                    const Projection& p, const std::string& label) {
    try {
      return compose_chain(links, p, label);
    } catch (const std::invalid_argument& e) {
      fail(ctx, e.what());
    }
  }

  int links_ = 0;
  std::string expect_from_;
  std::string pending_;
  bool emitted_ = false;
};
CATHFLOW_REGISTER_NODE(Compose);

}  // namespace
}  // namespace cathflow::registration
