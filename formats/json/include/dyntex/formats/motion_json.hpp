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

/// Packed form (schemas/motion.schema.json, "packed"): when every channel is a Fourier bone
/// channel with quantised coefficients (Channel::step > 0, e.g. a plant bake), write_motion
/// stores the channels in a binary sidecar "<file>.bin" (Exp-Golomb coded integers, layout in the
/// schema) and leaves "channels" empty in the JSON; read_motion reads either form back to the
/// same Motion. The top-level "compression_ratio" is then in bytes: float32 x, y of every node at
/// every frame (frames x nodes x 8 bytes) over the bytes of the JSON plus the sidecar.
/// The sidecar bytes, or empty when `m` cannot be packed.
std::string pack_motion_channels(const Motion& m);

/// The channels decoded from sidecar bytes; `file` names the sidecar in errors.
Result<std::vector<Channel>> unpack_motion_channels(const std::string& bytes, const std::string& file);

/// Writes `m` atomically (and its sidecar first, when it packs). The rig gives bone/node names and counts (stored for readers and checked
/// on reading by tools); `extra_info` is stored under "info" (e.g. "error_px",
/// "compression_ratio", the solver, the shot); "error_px" and "compression_ratio" found in it are
/// also written at the top level.
Status write_motion(const std::string& path, const Motion& m, const RigData& rig, const nlohmann::json& extra_info);

/// The JSON text of the unpacked form (every channel in the JSON).
std::string motion_to_string(const Motion& m, const RigData& rig, const nlohmann::json& extra_info);

/// Reads and validates (schemas/motion.schema.json) a motion file.
Result<Motion> read_motion(const std::string& path);

}  // namespace dyntex
