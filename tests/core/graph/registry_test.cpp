// Port type and node registries: stable names, lookups, closest-name suggestions.
#include <catch2/catch.hpp>

#include "core/graph/node.hpp"
#include "core/graph/port_types.hpp"
#include "core/types/geometry.hpp"
#include "core/types/mesh.hpp"
#include "core/types/volume.hpp"

using namespace cathflow;

TEST_CASE("port types of DESIGN.md are registered under their stable names") {
  auto& reg = PortTypeRegistry::instance();
  for (const char* n : {"Volume", "LabelVolume", "ContourStack", "Mesh", "MeshSeries", "Transform",
                        "Projection", "XrayFrame", "EcgSamples", "RPeak", "CardiacPhase", "Pose",
                        "Image2D", "Int", "Float", "String", "Any"}) {
    INFO(n);
    REQUIRE(reg.find(n) != nullptr);
  }
  REQUIRE(port_type_of<Volume>()->name == "Volume");
  REQUIRE(port_type_of<Mesh>()->name == "Mesh");
  REQUIRE(reg.find("NoSuchType") == nullptr);
  REQUIRE(PortTypeRegistry::compatible("Mesh", "Mesh"));
  REQUIRE(PortTypeRegistry::compatible("Mesh", "Any"));
  REQUIRE_FALSE(PortTypeRegistry::compatible("Mesh", "Volume"));
}

TEST_CASE("registering a port type name twice with another C++ type is refused") {
  REQUIRE_THROWS_AS(PortTypeRegistry::instance().add("Mesh", "x", typeid(int), 0),
                    std::logic_error);
  // Same name and type again is a no-op.
  REQUIRE_NOTHROW(PortTypeRegistry::instance().add("Mesh", "x", typeid(Mesh), 0));
}

TEST_CASE("node registry knows the basic nodes, sorted, with suggestions") {
  auto& reg = NodeRegistry::instance();
  for (const char* t : {"core.Counter", "core.Constant", "core.PassThrough", "core.Scale",
                        "core.Add", "core.Sleep", "core.Sink"})
    REQUIRE(reg.find(t) != nullptr);
  auto all = reg.all();
  REQUIRE(
      std::is_sorted(all.begin(), all.end(), [](auto* a, auto* b) { return a->type < b->type; }));
  REQUIRE(reg.closest("core.Countr").front() == "core.Counter");
  REQUIRE(reg.closest("Counter").front() == "core.Counter");
  const NodeDecl* c = reg.find("core.Counter");
  REQUIRE(c->category() == "core");
  REQUIRE(c->is_source);
  REQUIRE(c->find_param("count")->default_value == 10);
}

TEST_CASE("a duplicate node type id is a programming error") {
  NodeDecl d("core.Counter", "again");
  REQUIRE_THROWS_AS(NodeRegistry::instance().add(d), std::logic_error);
  NodeDecl bad("NoCategory", "x");
  REQUIRE_THROWS_AS(NodeRegistry::instance().add(bad), std::logic_error);
}

TEST_CASE("transforms compose only when their frames chain") {
  Transform a{Mat4::translation({1, 0, 0}), "mri_image", "patient"};
  Transform b{Mat4::translation({0, 2, 0}), "patient", "mr_table"};
  Transform c = compose(a, b);
  REQUIRE(c.from == "mri_image");
  REQUIRE(c.to == "mr_table");
  REQUIRE(c.apply({0, 0, 0}) == Vec3{1, 2, 0});
  try {
    compose(b, a);
    FAIL("expected a frame mismatch");
  } catch (const std::invalid_argument& e) {
    REQUIRE(std::string(e.what()).find("'mr_table'") != std::string::npos);
    REQUIRE(std::string(e.what()).find("'mri_image'") != std::string::npos);
  }
}
