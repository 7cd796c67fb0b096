#pragma once
// CardMesh: the textured triangles of one layer, skinned to the bones (method.md 5, Fig. 8).
#include <array>
#include <glm/vec2.hpp>
#include <vector>

namespace dyntex {

constexpr int kMaxInfluences = 4;

struct CardVertex {
    glm::dvec2 rest{0, 0};   ///< px, canvas position at rest
    glm::dvec2 uv{0, 0};     ///< texture coordinate in the layer image, 0..1, origin top-left
    std::array<int, kMaxInfluences> bones{0, 0, 0, 0};        ///< bone indices
    std::array<float, kMaxInfluences> weights{1, 0, 0, 0};    ///< sum to 1; unused slots weight 0
};

struct CardMesh {
    int layer = 0;                              ///< index into LayerStack::layers
    std::vector<CardVertex> vertices;
    std::vector<std::array<int, 3>> triangles;  ///< vertex indices
};

/// All of a shot's card meshes, one per animated layer.
struct CardSet {
    std::vector<CardMesh> meshes;
};

}  // namespace dyntex
