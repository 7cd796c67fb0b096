// Temporary: lets the tool link while the rig room is being written.
#include "dyntex/rig/auto_skeleton.hpp"
#include "dyntex/rig/regions.hpp"
namespace dyntex {
Result<std::vector<RegionMap>> compute_regions(const RigData&, const LayerStack&, const RegionOptions&, std::vector<LayerRegionReport>*) { return Error{"", "", "regions not built yet", 1}; }
Result<CardSet> build_cards(const RigData&, const LayerStack&, const RegionOptions&, std::vector<LayerRegionReport>*) { return Error{"", "", "regions not built yet", 1}; }
Result<CardSet> build_cards(const RigData&, const LayerStack&, const RegionOptions&, const std::vector<RegionMap>&) { return Error{"", "", "regions not built yet", 1}; }
bool mesh_is_static(const CardMesh&) { return true; }
glm::dvec2 skin_vertex(const CardVertex& v, const std::vector<glm::dmat3>&) { return v.rest; }
PlantGroup guess_plant_group(const std::string& n) { PlantGroup g; g.name = n; return g; }
bool layer_is_background(const Layer&, const LayerStack&, double, std::string*) { return false; }
Result<RigData> auto_skeleton(const LayerStack&, const AutoSkeletonOptions&, std::vector<AutoSkeletonLayerReport>*) { return Error{"", "", "auto skeleton not built yet", 1}; }
}
