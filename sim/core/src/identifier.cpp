#include "dyntex/core/identifier.hpp"

#include <algorithm>

namespace dyntex {

std::string sanitise_identifier(const std::string& name, std::vector<std::string>& taken) {
    std::string id;
    for (char c : name) {
        const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
        id += ok ? c : '_';
    }
    if (id.empty() || (id[0] >= '0' && id[0] <= '9')) id = "_" + id;
    std::string out = id;
    for (int n = 1; std::find(taken.begin(), taken.end(), out) != taken.end(); ++n) out = id + "_" + std::to_string(n);
    taken.push_back(out);
    return out;
}

}  // namespace dyntex
