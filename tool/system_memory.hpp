#pragma once
// What memory this process may still take, for `render` to decide how many frames it renders at
// once (Linux: /proc and the cgroup v2 files; elsewhere nothing is known and nothing is capped).
#include <cstdint>
#include <optional>

namespace dyntex::tool {

/// Bytes the system can still give: MemAvailable (/proc/meminfo), or the room left under this
/// process's cgroup (v2) memory.max when that is nearer; nullopt when neither can be read.
std::optional<std::uint64_t> available_memory_bytes();

/// This process's resident bytes (/proc/self/statm); nullopt when unknown.
std::optional<std::uint64_t> resident_bytes();

}  // namespace dyntex::tool
