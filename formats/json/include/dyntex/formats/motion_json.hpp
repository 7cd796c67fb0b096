#pragma once
// Motion files (*.motion.json, schemas/motion.schema.json): a baked loop as truncated Fourier
// series (or uniform samples) per channel. Written deterministically: fixed key order and
// shortest round-trip numbers, so the same motion gives the same bytes.
#include <string>

#include <nlohmann/json.hpp>

#include "dyntex/core/motion.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex {

/// Writes `m` atomically. The rig gives bone/node names and counts (stored for readers and checked
/// on reading by tools); `extra_info` is stored under "info" (e.g. "error_px",
/// "compression_ratio", the solver, the shot); "error_px" and "compression_ratio" found in it are
/// also written at the top level.
Status write_motion(const std::string& path, const Motion& m, const RigData& rig, const nlohmann::json& extra_info);

/// The file's JSON text (what write_motion writes).
std::string motion_to_string(const Motion& m, const RigData& rig, const nlohmann::json& extra_info);

/// Reads and validates (schemas/motion.schema.json) a motion file.
Result<Motion> read_motion(const std::string& path);

}  // namespace dyntex
