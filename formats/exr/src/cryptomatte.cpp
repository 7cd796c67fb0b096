#include "dyntex/formats/cryptomatte.hpp"

#include <OpenEXR/ImfIDManifest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

namespace dyntex {

float cryptomatte_id(const std::string& name) {
    // Specification 1.2, "Floating point conversion": the bits copied, the exponent clamped.
    const std::uint32_t h = Imf::IDManifest::MurmurHash32(name);
    const std::uint32_t exponent = std::clamp<std::uint32_t>((h >> 23) & 0xffu, 1u, 254u);
    const std::uint32_t bits = (h & 0x807fffffu) | (exponent << 23);
    float f = 0;
    std::memcpy(&f, &bits, 4);
    return f;
}

namespace {
std::string hex8(std::uint32_t v) {
    char hex[9];
    std::snprintf(hex, sizeof hex, "%08x", static_cast<unsigned>(v));
    return hex;
}
}  // namespace

std::string cryptomatte_hex(float id) {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &id, 4);
    return hex8(bits);
}

std::string cryptomatte_key(const std::string& type) { return hex8(Imf::IDManifest::MurmurHash32(type)).substr(0, 7); }

std::vector<std::string> cryptomatte_channels(const std::string& type, int ranks) {
    std::vector<std::string> out;
    for (int set = 0; 2 * set < ranks; ++set) {
        char n[12];
        std::snprintf(n, sizeof n, "%02d", set);
        for (const char* c : {"R", "G", "B", "A"}) out.push_back(type + n + "." + c);
    }
    return out;
}

std::string cryptomatte_manifest(const std::vector<std::string>& names) {
    nlohmann::json m = nlohmann::json::object();  // an std::map: sorted by name
    for (const std::string& n : names) m[n] = cryptomatte_hex(cryptomatte_id(n));
    return m.dump();
}

}  // namespace dyntex
