#include "system_memory.hpp"

#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>

namespace dyntex::tool {

namespace {
std::optional<std::uint64_t> read_number(const std::string& path) {
    std::ifstream in(path);
    std::uint64_t v = 0;
    if (in >> v) return v;
    return std::nullopt;  // missing, or "max" (no limit)
}

// The cgroup v2 directory of this process ("0::/path" in /proc/self/cgroup).
std::optional<std::string> cgroup_dir() {
    std::ifstream in("/proc/self/cgroup");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("0::", 0) == 0) return "/sys/fs/cgroup" + line.substr(3);
    return std::nullopt;
}
}  // namespace

std::optional<std::uint64_t> available_memory_bytes() {
    std::optional<std::uint64_t> out;
    {
        std::ifstream in("/proc/meminfo");
        std::string key;
        std::uint64_t kb = 0;
        std::string unit;
        while (in >> key >> kb >> unit)
            if (key == "MemAvailable:") { out = kb * 1024; break; }
    }
    if (const auto dir = cgroup_dir()) {
        const auto max = read_number(*dir + "/memory.max"), cur = read_number(*dir + "/memory.current");
        if (max && cur) {
            const std::uint64_t room = *max > *cur ? *max - *cur : 0;
            out = out ? std::min(*out, room) : room;
        }
    }
    return out;
}

std::optional<std::uint64_t> resident_bytes() {
    std::ifstream in("/proc/self/statm");
    std::uint64_t size = 0, resident = 0;
    if (!(in >> size >> resident)) return std::nullopt;
    return resident * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
}

}  // namespace dyntex::tool
