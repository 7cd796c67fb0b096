#include "dyntex/render/id_matte.hpp"

#include <algorithm>
#include <cstdint>
#include <cstring>

namespace dyntex::render {

namespace {

std::uint32_t bits_of(float f) {
    std::uint32_t u = 0;
    std::memcpy(&u, &f, 4);
    return u;
}

struct Share {
    float id, c;
    std::uint32_t bits;
};

}  // namespace

void IdShareSums::reset(const std::vector<IdMatteLayer>& layers) {
    boxes.clear();
    for (const IdMatteLayer& l : layers) boxes.push_back({l.frame->x, l.frame->y, l.frame->image.width, l.frame->image.height});
    sums.resize(boxes.size());
    for (std::size_t l = 0; l < boxes.size(); ++l)
        sums[l].assign(static_cast<std::size_t>(std::max(0, boxes[l].w)) * static_cast<std::size_t>(std::max(0, boxes[l].h)), 0.0f);
}

void add_id_shares(int width, int height, const std::vector<IdMatteLayer>& layers, const std::vector<IdMatteGroup>& groups,
                   float weight, IdShareSums& acc) {
    const int L = static_cast<int>(layers.size());
    if (L == 0) return;
    // Walking the layers top to bottom, a group opens at its top layer (outer ones first) and
    // closes after its bottom one (inner ones first).
    std::vector<std::vector<const IdMatteGroup*>> opens(static_cast<std::size_t>(L)), closes(static_cast<std::size_t>(L));
    for (const IdMatteGroup& g : groups) {
        if (g.first < 0 || g.last >= L || g.first > g.last) continue;
        opens[static_cast<std::size_t>(g.last)].push_back(&g);
        closes[static_cast<std::size_t>(g.first)].push_back(&g);
    }
    for (auto& o : opens) std::sort(o.begin(), o.end(), [](auto* a, auto* b) { return a->first < b->first; });
    for (auto& c : closes) std::sort(c.begin(), c.end(), [](auto* a, auto* b) { return a->last < b->last; });
    const bool any_groups = !groups.empty();

    struct Open {
        float T, P, g;
    };
    std::vector<Open> open(groups.size() + 1);
    std::vector<int> rows;  // the layers (top first) whose box holds this row, or every layer with groups
    for (int y = 0; y < height; ++y) {
        rows.clear();
        for (int l = L - 1; l >= 0; --l) {
            const LayerFrame& f = *layers[static_cast<std::size_t>(l)].frame;
            if (any_groups || (y >= f.y && y < f.y + f.image.height && f.image.width > 0)) rows.push_back(l);
        }
        for (int x = 0; x < width; ++x) {
            float T = 1.0f;
            std::size_t depth = 0;
            for (int l : rows) {
                const IdMatteLayer& layer = layers[static_cast<std::size_t>(l)];
                for (const IdMatteGroup* g : opens[static_cast<std::size_t>(l)]) {
                    open[depth++] = {T, 1.0f, g->opacity};
                    T *= g->opacity;
                }
                const LayerFrame& f = *layer.frame;
                const int ix = x - f.x, iy = y - f.y;
                float a_part = 0.0f;
                if (ix >= 0 && iy >= 0 && ix < f.image.width && iy < f.image.height) a_part = f.image.at(ix, iy)[3];
                if (a_part > 0.0f) {
                    // Its own alpha (its part is drawn times its groups' fades); T holds those fades.
                    const float a = layer.fade > 0.0f ? std::min(1.0f, a_part / layer.fade) : 0.0f;
                    const float c = a * T;
                    if (c > 0.0f) {
                        const IdShareSums::Box& b = acc.boxes[static_cast<std::size_t>(l)];
                        acc.sums[static_cast<std::size_t>(l)][static_cast<std::size_t>(y - b.y) * static_cast<std::size_t>(b.w) +
                                                              static_cast<std::size_t>(x - b.x)] += weight * c;
                    }
                    T *= 1.0f - a;
                    if (depth > 0) open[depth - 1].P *= 1.0f - a;
                }
                for (std::size_t k = 0; k < closes[static_cast<std::size_t>(l)].size(); ++k) {
                    const Open o = open[--depth];
                    const float keep = 1.0f - o.g * (1.0f - o.P);
                    T = o.T * keep;
                    if (depth > 0) open[depth - 1].P *= keep;
                }
            }
        }
    }
}

void rank_id_shares(int width, int height, const std::vector<IdMatteLayer>& layers, const IdShareSums& acc, int ranks,
                    std::vector<float>& out) {
    const auto npx = static_cast<std::size_t>(std::max(0, width)) * static_cast<std::size_t>(std::max(0, height));
    const auto stride = static_cast<std::size_t>(std::max(0, ranks)) * 2;
    out.assign(npx * stride, 0.0f);
    const int L = static_cast<int>(layers.size());
    if (ranks <= 0 || L == 0) return;
    std::vector<Share> shares;
    shares.reserve(static_cast<std::size_t>(L));
    std::vector<int> rows;  // the layers (top first) whose sums' box holds this row
    for (int y = 0; y < height; ++y) {
        rows.clear();
        for (int l = L - 1; l >= 0; --l) {
            const IdShareSums::Box& b = acc.boxes[static_cast<std::size_t>(l)];
            if (y >= b.y && y < b.y + b.h && b.w > 0) rows.push_back(l);
        }
        for (int x = 0; x < width; ++x) {
            shares.clear();
            for (int l : rows) {
                const IdShareSums::Box& b = acc.boxes[static_cast<std::size_t>(l)];
                if (x < b.x || x >= b.x + b.w) continue;
                const float c = acc.sums[static_cast<std::size_t>(l)][static_cast<std::size_t>(y - b.y) * static_cast<std::size_t>(b.w) +
                                                                      static_cast<std::size_t>(x - b.x)];
                if (!(c > 0.0f)) continue;
                const float id = layers[static_cast<std::size_t>(l)].id;
                const std::uint32_t bits = bits_of(id);
                auto same = std::find_if(shares.begin(), shares.end(), [&](const Share& s) { return s.bits == bits; });
                if (same != shares.end()) same->c += c;
                else shares.push_back({id, c, bits});
            }
            if (shares.empty()) continue;
            std::sort(shares.begin(), shares.end(),
                      [](const Share& a, const Share& b) { return a.c != b.c ? a.c > b.c : a.bits < b.bits; });
            float* px = &out[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * stride];
            const std::size_t n = std::min(shares.size(), static_cast<std::size_t>(ranks));
            for (std::size_t r = 0; r < n; ++r) {
                px[2 * r] = shares[r].id;
                px[2 * r + 1] = shares[r].c;
            }
        }
    }
}

void id_mattes(int width, int height, const std::vector<IdMatteLayer>& layers, const std::vector<IdMatteGroup>& groups,
               int ranks, std::vector<float>& out) {
    IdShareSums acc;
    if (ranks > 0 && !layers.empty()) {
        acc.reset(layers);
        add_id_shares(width, height, layers, groups, 1.0f, acc);
    }
    rank_id_shares(width, height, layers, acc, ranks, out);  // zeros without ranks or layers
}

}  // namespace dyntex::render
