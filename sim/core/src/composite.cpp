#include "dyntex/core/composite.hpp"

namespace dyntex {

void composite_layer(ImageRGBA& out, const Layer& l) {
    if (!l.visible) return;
    for (int y = 0; y < l.image.height; ++y)
            for (int x = 0; x < l.image.width; ++x) {
                const int cx = x + l.x, cy = y + l.y;
                if (cx < 0 || cy < 0 || cx >= out.width || cy >= out.height) continue;
                const float* s = l.image.at(x, y);
                float* d = out.at(cx, cy);
                const float a = s[3] * l.opacity;
                if (l.blend == BlendMode::Normal) {
                    for (int c = 0; c < 4; ++c) d[c] = s[c] * l.opacity + (1 - a) * d[c];
                    continue;
                }
                // The general form on straight colours (see the header).
                if (a <= 0) continue;
                const double ab = d[3];
                for (int c = 0; c < 3; ++c) {
                    const double cs = s[c] / s[3], cb = ab > 0 ? d[c] / ab : 0.0;
                    const double B = l.blend == BlendMode::Multiply ? cs * cb : l.blend == BlendMode::Screen ? cs + cb - cs * cb : cs + cb;
                    d[c] = static_cast<float>(cs * a * (1 - ab) + cb * ab * (1 - a) + a * ab * B);
                }
                d[3] = a + (1 - a) * d[3];
            }
}

ImageRGBA composite_layers(const LayerStack& stack) {
    ImageRGBA out;
    out.width = stack.canvas_width;
    out.height = stack.canvas_height;
    out.pixels.assign(static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height) * 4, 0.0f);
    for (const Layer& l : stack.layers) composite_layer(out, l);
    return out;
}

}  // namespace dyntex
