#include "dyntex/formats/plate_sequence.hpp"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <numeric>
#include <thread>

namespace fs = std::filesystem;

namespace dyntex {

std::vector<int> find_plate_frames(const std::string& pattern_in) {
    const std::string pattern = with_frame_token(pattern_in);
    std::size_t start = 0, end = 0;
    std::vector<int> frames;
    if (!find_frame_token(pattern, start, end)) return frames;
    // "plates/shot." before the token: the folder "plates", and names that start "shot.".
    const fs::path head(pattern.substr(0, start));
    const fs::path dir = head.parent_path().empty() ? fs::path(".") : head.parent_path();
    const std::string name_head = head.filename().string();
    const std::string tail = pattern.substr(end);
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), stop; !ec && it != stop; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.size() <= name_head.size() + tail.size() || name.compare(0, name_head.size(), name_head) != 0 ||
            name.compare(name.size() - tail.size(), tail.size(), tail) != 0)
            continue;
        const std::string digits = name.substr(name_head.size(), name.size() - name_head.size() - tail.size());
        const std::size_t first = digits[0] == '-' ? 1 : 0;
        if (digits.size() <= first || digits.size() > 10 || digits.find_first_not_of("0123456789", first) != std::string::npos)
            continue;
        const long long f = std::stoll(digits);
        if (f < -2147483647LL || f > 2147483647LL) continue;
        // Exactly the name the pattern gives that frame (its padding), in the pattern's folder.
        const fs::path expanded(expand_frame_pattern(pattern, static_cast<int>(f)));
        if (expanded.filename().string() != name) continue;
        frames.push_back(static_cast<int>(f));
    }
    std::sort(frames.begin(), frames.end());
    frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
    return frames;
}

namespace {

std::string window_text(const std::array<int, 4>& w) {
    return "(" + std::to_string(w[0]) + ", " + std::to_string(w[1]) + ")-(" + std::to_string(w[2]) + ", " + std::to_string(w[3]) + ")";
}

// The first way plate `p`'s layout differs from the reference's, or "" when it does not. The
// layer parts' data windows follow what each frame draws, so only the composite's is compared.
std::string layout_difference(const PlateInfo& p, const PlateInfo& ref) {
    if (p.display_window != ref.display_window)
        return "display window " + window_text(p.display_window) + ", not " + window_text(ref.display_window);
    if (p.parts.size() != ref.parts.size())
        return std::to_string(p.parts.size()) + " parts, not " + std::to_string(ref.parts.size());
    for (std::size_t i = 0; i < p.parts.size(); ++i) {
        const PlateInfo::Part &a = p.parts[i], &b = ref.parts[i];
        const std::string which = "part " + std::to_string(i) + (b.name.empty() ? "" : " ('" + b.name + "')");
        if (a.name != b.name) return which + " is named '" + a.name + "'";
        if (a.channels != b.channels) {
            for (const std::string& c : b.channels)
                if (std::find(a.channels.begin(), a.channels.end(), c) == a.channels.end()) return which + " lacks channel " + c;
            for (const std::string& c : a.channels)
                if (std::find(b.channels.begin(), b.channels.end(), c) == b.channels.end()) return which + " has channel " + c + " besides";
            return which + "'s channels differ";
        }
        if (i == 0 && a.data_window != b.data_window)
            return which + "'s data window is " + window_text(a.data_window) + ", not " + window_text(b.data_window);
    }
    if (p.compression != ref.compression) return "compression " + p.compression + ", not " + ref.compression;
    if (p.colour_space != ref.colour_space) return "colour space '" + p.colour_space + "', not '" + ref.colour_space + "'";
    if (p.fps != ref.fps) return "frame rate " + std::to_string(p.fps) + ", not " + std::to_string(ref.fps);
    if (p.aces_container != ref.aces_container) return p.aces_container ? "an ACES container" : "not an ACES container";
    // Motion blur: a sharp plate among blurred ones (or another shutter) cuts visibly in comp.
    auto blur = [](const PlateInfo& q) {
        if (!q.shutter) return std::string("sharp");
        return "blurred by a " + shutter_phrase(q.shutter->angle, q.shutter->offset, q.shutter->samples);
    };
    if (p.shutter != ref.shutter) return blur(p) + ", not " + blur(ref);
    if (p.id_mattes.size() != ref.id_mattes.size()) return std::to_string(p.id_mattes.size()) + " Cryptomatte types, not " + std::to_string(ref.id_mattes.size());
    for (std::size_t i = 0; i < p.id_mattes.size(); ++i)
        if (p.id_mattes[i].type != ref.id_mattes[i].type || p.id_mattes[i].ranks != ref.id_mattes[i].ranks)
            return "Cryptomatte " + p.id_mattes[i].type + " of " + std::to_string(p.id_mattes[i].ranks) + " ranks, not " +
                   ref.id_mattes[i].type + " of " + std::to_string(ref.id_mattes[i].ranks);
    return {};
}

}  // namespace

PlateSequenceReport check_plate_sequence(const std::string& pattern, const std::optional<std::vector<int>>& frames,
                                         bool read_pixels, int threads) {
    PlateSequenceReport r;
    r.pattern = with_frame_token(pattern);
    if (frames) {
        r.frames = *frames;
    } else {
        // From the first frame on disk to the last, at the step between them (every second frame
        // of a `1001-1240x2` render is not a gap).
        const std::vector<int> found = find_plate_frames(r.pattern);
        int step = 0;
        for (std::size_t i = 1; i < found.size(); ++i) step = std::gcd(step, found[i] - found[i - 1]);
        if (step <= 0) step = 1;
        if (!found.empty())
            for (long long f = found.front(); f <= found.back(); f += step) r.frames.push_back(static_cast<int>(f));
    }
    // Each plate on its own (in parallel: decoding is most of the time), then compared in frame
    // order, so the report is the same for any thread count.
    struct Read {
        std::string path;
        bool exists = false;
        std::optional<PlateInfo> info;
        std::string damage;
    };
    std::vector<Read> reads(r.frames.size());
    std::atomic<std::size_t> next{0};
    auto work = [&] {
        for (std::size_t i; (i = next++) < reads.size();) {
            Read& rd = reads[i];
            rd.path = expand_frame_pattern(r.pattern, r.frames[i]);
            std::error_code ec;
            if (!(rd.exists = fs::exists(rd.path, ec))) continue;
            Result<PlateInfo> info = read_plate_info(rd.path, read_pixels ? PlateRead::Pixels : PlateRead::Chunks);
            if (!info) {
                rd.damage = (info.error().where.empty() ? "" : info.error().where + " ") + info.error().message;
                continue;
            }
            rd.info = std::move(info.value());
        }
    };
    {
        std::vector<std::thread> pool;
        const std::size_t n = std::min<std::size_t>(static_cast<std::size_t>(std::max(1, threads)), reads.size());
        for (std::size_t t = 1; t < n; ++t) pool.emplace_back(work);
        work();
        for (std::thread& t : pool) t.join();
    }
    for (std::size_t i = 0; i < r.frames.size(); ++i) {
        const int f = r.frames[i];
        auto problem = [&](const std::string& what) { r.problems.push_back({f, reads[i].path, what}); };
        if (!reads[i].exists) {
            problem("missing");
            continue;
        }
        ++r.present;
        if (!reads[i].info) {
            problem("damaged: " + reads[i].damage);
            continue;
        }
        std::optional<PlateInfo>& info = reads[i].info;
        if (info->frame && *info->frame != f) {
            problem("says it is frame " + std::to_string(*info->frame) + " (dyntex:frame): renamed from another frame's plate?");
            continue;
        }
        if (!r.reference) {
            r.reference = std::move(*info);
            r.reference_frame = f;
            continue;
        }
        const std::string ref = "frame " + std::to_string(r.reference_frame) + "'s";
        if (const std::string d = layout_difference(*info, *r.reference); !d.empty()) {
            problem("its layout is not " + ref + ": " + d);
            continue;
        }
        if (info->render_key != r.reference->render_key)
            problem("made by another render: render key " + (info->render_key.empty() ? "none" : info->render_key) + ", " + ref +
                    " is " + (r.reference->render_key.empty() ? "none" : r.reference->render_key) +
                    " (another bake, shot or options)");
    }
    return r;
}

}  // namespace dyntex
