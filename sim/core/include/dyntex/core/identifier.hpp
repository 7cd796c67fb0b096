#pragma once
// One naming rule for what the writers name after layers, groups and bones: EXR parts, glTF
// nodes, USD prims. So a script can go from a plate's part to the USD prim of the same layer.
#include <string>
#include <vector>

namespace dyntex {

/// A valid identifier ([A-Za-z_][A-Za-z0-9_]*) from any name: every other byte (a space, '-',
/// UTF-8) becomes '_', and a name that starts with a digit (or is empty) gets a '_' in front;
/// unique against `taken` (a name already there gets _1, _2, ...), to which it is appended.
std::string sanitise_identifier(const std::string& name, std::vector<std::string>& taken);

}  // namespace dyntex
