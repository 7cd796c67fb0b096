#pragma once
// Cryptomatte (Psyop's ID-matte convention, specification 1.2; what Nuke's, Fusion's and
// Blender's Cryptomatte nodes read): a plate's ID mattes as float channels and header metadata.
//
// - Ids: MurmurHash3_x86_32 of the name (seed 0; OpenEXR's IDManifest::MurmurHash32), its
//   exponent bits clamped to 1..254 so that no id is a denormal, an infinity or a NaN, the 32
//   bits then read as a float ("uint32_to_float32").
// - Channels: <type>00.R, .G, .B, .A, <type>01.R, ...: rank 0's id and share, rank 1's id and
//   share, ...; two ranks a channel set, 32-bit float.
// - Metadata (in the part that holds the channels): cryptomatte/<key>/name (the type),
//   /hash "MurmurHash3_32", /conversion "uint32_to_float32", /manifest (JSON: each name and its
//   id's bits as 8 hex digits); <key> is the first 7 hex digits of the type name's hash.
#include <string>
#include <vector>

namespace dyntex {

/// The type name dyntex writes its layer mattes under.
inline constexpr const char* kCryptomatteType = "CryptoLayer";

/// The id a name's pixels carry.
float cryptomatte_id(const std::string& name);
/// The id's 32 bits as 8 lower-case hex digits (the manifest's form).
std::string cryptomatte_hex(float id);
/// The metadata key of a Cryptomatte type: the first 7 hex digits of its name's hash.
std::string cryptomatte_key(const std::string& type);
/// The channels of `ranks` ranks: ceil(ranks / 2) sets of R, G, B, A.
std::vector<std::string> cryptomatte_channels(const std::string& type, int ranks);
/// The manifest: a JSON object of each name and its id's hex digits, sorted by name.
std::string cryptomatte_manifest(const std::vector<std::string>& names);

}  // namespace dyntex
