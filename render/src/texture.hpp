// A layer's texture: its mip pyramid (box-filtered levels) and the bilinear reads the pixel loop
// makes of it, transparent outside the image.
// Internal to renderer.cpp: included by it only, in its translation unit (an anonymous
// namespace, so the pixel loop inlines as it did in one file). How a frame is made is at the top
// of renderer.cpp.
#pragma once

#include <cstddef>
#include <cstring>
#include <vector>

#include "dyntex/core/image.hpp"

namespace dyntex::render {
namespace {

struct Texture {
    std::vector<ImageRGBA> levels;  // levels[0] is the layer image; each next is a 2x2 box mean
};

Texture build_mips(const ImageRGBA& base) {
    Texture t;
    t.levels.push_back(base);
    while (t.levels.back().width > 1 || t.levels.back().height > 1) {
        const ImageRGBA& src = t.levels.back();
        ImageRGBA dst;
        dst.width = std::max(1, (src.width + 1) / 2);
        dst.height = std::max(1, (src.height + 1) / 2);
        dst.pixels.assign(static_cast<std::size_t>(dst.width) * dst.height * 4, 0.0f);
        for (int y = 0; y < dst.height; ++y)
            for (int x = 0; x < dst.width; ++x) {
                float* d = dst.at(x, y);
                // Texels past an odd edge count as transparent (the texture's border).
                for (int dy = 0; dy < 2; ++dy)
                    for (int dx = 0; dx < 2; ++dx) {
                        const int sx = 2 * x + dx, sy = 2 * y + dy;
                        if (sx >= src.width || sy >= src.height) continue;
                        const float* s = src.at(sx, sy);
                        for (int c = 0; c < 4; ++c) d[c] += 0.25f * s[c];
                    }
            }
        t.levels.push_back(std::move(dst));
        if (t.levels.size() > 24) break;
    }
    return t;
}

inline void texel(const ImageRGBA& im, int i, int j, float w, float* acc) {
    if (i < 0 || j < 0 || i >= im.width || j >= im.height) return;
    const float* p = im.at(i, j);
    acc[0] += w * p[0];
    acc[1] += w * p[1];
    acc[2] += w * p[2];
    acc[3] += w * p[3];
}

// Bilinear at texel coordinates (s, t), texel k's centre at k; transparent outside.
[[gnu::always_inline]] inline void bilinear(const ImageRGBA& im, double s, double t, float w, float* acc) {
    if (!(s > -1.0 && t > -1.0 && s < im.width && t < im.height)) return;
    // floor() for s, t > -1: truncation of s + 1 (exact, and no libm call).
    const int i = static_cast<int>(s + 1.0) - 1, j = static_cast<int>(t + 1.0) - 1;
    const double fs = i, ft = j;
    const auto a = static_cast<float>(s - fs), b = static_cast<float>(t - ft);
    if (i >= 0 && j >= 0 && i + 1 < im.width && j + 1 < im.height) {
        const float* p00 = im.at(i, j);
        const float* p10 = p00 + 4;
        const float* p01 = p00 + static_cast<std::size_t>(im.width) * 4;
        const float* p11 = p01 + 4;
        // The row below is the one the next pixel row reads first (measured ~5 % a frame).
        __builtin_prefetch(p01 + static_cast<std::size_t>(im.width) * 4);
        const float w00 = w * (1 - a) * (1 - b), w10 = w * a * (1 - b), w01 = w * (1 - a) * b, w11 = w * a * b;
        // One RGBA texel is one 4-float vector (GCC vector extension: SSE on x86-64, NEON on
        // ARM); the same operations in the same order per channel as the scalar form.
        using v4 = float __attribute__((vector_size(16)));
        v4 q00, q10, q01, q11, r;
        std::memcpy(&q00, p00, 16);
        std::memcpy(&q10, p10, 16);
        std::memcpy(&q01, p01, 16);
        std::memcpy(&q11, p11, 16);
        std::memcpy(&r, acc, 16);
        r += w00 * q00 + w10 * q10 + w01 * q01 + w11 * q11;
        std::memcpy(acc, &r, 16);
        return;
    }
    texel(im, i, j, w * (1 - a) * (1 - b), acc);
    texel(im, i + 1, j, w * a * (1 - b), acc);
    texel(im, i, j + 1, w * (1 - a) * b, acc);
    texel(im, i + 1, j + 1, w * a * b, acc);
}

}  // namespace
}  // namespace dyntex::render
