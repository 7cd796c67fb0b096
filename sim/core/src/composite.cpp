#include "dyntex/core/composite.hpp"

#include <algorithm>
#include <vector>

namespace dyntex {

namespace {

// Premultiplied source pixel s, faded by `opacity`, onto d by `mode`.
inline void blend_px(const float* s, float opacity, BlendMode mode, float* d) {
    const float a = s[3] * opacity;
    if (mode == BlendMode::Normal) {
        for (int c = 0; c < 4; ++c) d[c] = s[c] * opacity + (1 - a) * d[c];
        return;
    }
    // The general form on straight colours (see the header).
    const float faded[4] = {s[0] * opacity, s[1] * opacity, s[2] * opacity, a};
    blend_general(mode, faded, d);
}

void composite_with(ImageRGBA& out, const Layer& l, float opacity) {
    if (!l.visible) return;
    for (int y = 0; y < l.image.height; ++y)
        for (int x = 0; x < l.image.width; ++x) {
            const int cx = x + l.x, cy = y + l.y;
            if (cx < 0 || cy < 0 || cx >= out.width || cy >= out.height) continue;
            blend_px(l.image.at(x, y), opacity, l.blend, out.at(cx, cy));
        }
}

// Canvas box [x0, x1) x [y0, y1) of a group's layers' images.
struct Box {
    int x0, y0, x1, y1;
};
Box group_box(const LayerStack& s, const LayerGroup& g, int width, int height) {
    Box b{width, height, 0, 0};
    for (int i = std::max(0, g.first); i <= std::min(g.last, static_cast<int>(s.layers.size()) - 1); ++i) {
        const Layer& l = s.layers[static_cast<std::size_t>(i)];
        if (!l.visible || l.image.width <= 0 || l.image.height <= 0) continue;
        b.x0 = std::min(b.x0, std::max(0, l.x));
        b.y0 = std::min(b.y0, std::max(0, l.y));
        b.x1 = std::max(b.x1, std::min(width, l.x + l.image.width));
        b.y1 = std::max(b.y1, std::min(height, l.y + l.image.height));
    }
    return b;
}

}  // namespace

void composite_layer(ImageRGBA& out, const Layer& l) { composite_with(out, l, l.opacity); }

float opacity_in_groups(const LayerStack& stack, std::size_t i) {
    float fade = 1.0f;
    for (const LayerGroup& g : stack.groups)
        if (static_cast<int>(i) >= g.first && static_cast<int>(i) <= g.last) fade *= g.opacity;
    if (!(fade > 0)) return 0.0f;
    return std::min(1.0f, stack.layers[i].opacity / fade);
}

void composite_stack(const LayerStack& stack, ImageRGBA& canvas,
                     const std::function<const Layer*(std::size_t)>& layer_of) {
    // Open groups, outermost first: the backdrop under each (over its box) when it opened.
    struct Open {
        const LayerGroup* group;
        Box box;
        std::vector<float> below;
    };
    std::vector<Open> open;
    std::vector<const LayerGroup*> order;  // by first layer, outer (longer) before inner
    for (const LayerGroup& g : stack.groups) order.push_back(&g);
    std::stable_sort(order.begin(), order.end(), [](const LayerGroup* a, const LayerGroup* b) {
        return a->first != b->first ? a->first < b->first : a->last > b->last;
    });
    std::size_t next = 0;
    for (std::size_t i = 0; i < stack.layers.size(); ++i) {
        for (; next < order.size() && order[next]->first <= static_cast<int>(i); ++next) {
            if (order[next]->last < static_cast<int>(i)) continue;  // empty or malformed: nothing to fade
            Open o{order[next], group_box(stack, *order[next], canvas.width, canvas.height), {}};
            for (int y = o.box.y0; y < o.box.y1; ++y) {
                float* row = canvas.at(o.box.x0, y);
                o.below.insert(o.below.end(), row, row + (o.box.x1 - o.box.x0) * 4);
                if (o.group->isolated) std::fill_n(row, (o.box.x1 - o.box.x0) * 4, 0.0f);  // onto transparency
            }
            open.push_back(std::move(o));
        }
        const Layer& base = stack.layers[i];
        if (base.visible) {
            const Layer* l = layer_of ? layer_of(i) : nullptr;
            composite_with(canvas, l ? *l : base, opacity_in_groups(stack, i));
        }
        // Groups whose top layer this is, innermost first: pass through C = C_below + g (C - C_below);
        // isolated, the group's composite G (the canvas now) faded by g onto C_below by its mode.
        while (!open.empty() && open.back().group->last <= static_cast<int>(i)) {
            const Open& o = open.back();
            const float g = o.group->opacity;
            std::size_t k = 0;
            for (int y = o.box.y0; y < o.box.y1; ++y) {
                float* d = canvas.at(o.box.x0, y);
                if (!o.group->isolated) {
                    for (int c = 0; c < (o.box.x1 - o.box.x0) * 4; ++c, ++k) d[c] = o.below[k] + g * (d[c] - o.below[k]);
                    continue;
                }
                for (int x = o.box.x0; x < o.box.x1; ++x, d += 4, k += 4) {
                    float G[4];
                    std::copy_n(d, 4, G);
                    std::copy_n(&o.below[k], 4, d);
                    blend_px(G, g, o.group->blend, d);
                }
            }
            open.pop_back();
        }
    }
}

ImageRGBA composite_layers(const LayerStack& stack) {
    ImageRGBA out;
    out.width = stack.canvas_width;
    out.height = stack.canvas_height;
    out.pixels.assign(static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height) * 4, 0.0f);
    composite_stack(stack, out, nullptr);
    return out;
}

}  // namespace dyntex
