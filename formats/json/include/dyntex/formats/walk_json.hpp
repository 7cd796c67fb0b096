#pragma once
// The shot file's "walk" section (schemas/walk.schema.json) -> WalkParams. Owned by the walk room.
#include <string>

#include <nlohmann/json.hpp>

#include "dyntex/core/status.hpp"
#include "dyntex/core/walk_params.hpp"

namespace dyntex {

/// `j` is the already schema-validated "walk" object; errors name `file` and pointers under "/walk".
Status parse_walk(const nlohmann::json& j, const std::string& file, WalkParams& out);

}  // namespace dyntex
