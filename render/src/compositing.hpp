// One pixel of a drawn layer made final (overlaps renormalised, vectors averaged, opacity) and
// composited "over" the frame below it, with the blend modes and the motion-vector shares.
// Internal to renderer.cpp: included by it only, in its translation unit (an anonymous
// namespace, so the pixel loop inlines as it did in one file). How a frame is made is at the top
// of renderer.cpp.
#pragma once

#include <algorithm>

#include "dyntex/core/composite.hpp"

namespace dyntex::render {
namespace {

// Overlaps inside a layer: the accumulated alpha A = sum_i c_i a_i (coverage x texture alpha)
// above 1 renormalises colour by 1/A, so a partly transparent (anti-aliased) texel of one card
// over another card does not pale the pixel (dividing by sum_i c_i would); at rest every pixel
// is covered once (sum c_i = 1, A = the texel's alpha <= 1) and nothing is rescaled. Vectors
// become (c a)-weighted means; then opacity.
// One pixel of it: rgba (4), its weight c > 0, fwd, bwd (2 each, or nullptr without vectors).
inline void finalise_px(float* rgba, float c, float* fwd, float* bwd, float opacity) {
    const float A = rgba[3];
    const float k = (A > 1.0f ? 1.0f / A : 1.0f) * opacity;
    if (k != 1.0f)
        for (int ch = 0; ch < 4; ++ch) rgba[ch] *= k;
    if (fwd) {
        const float m = 1.0f / c;
        fwd[0] *= m; fwd[1] *= m;
        bwd[0] *= m; bwd[1] *= m;
    }
}
// "Over": composite pixel C (4 floats) under a finalised layer pixel L: C = L + (1 - a_L) C.
// With vectors (W, F, B: the pixel's moving share and forward, backward sums; all nullptr
// without), a moving layer's vectors f, b enter as W = a_L + (1 - a_L) W, V = a_L v + (1 - a_L) V;
// a still layer (f == nullptr) has zero vectors: W and V only take the factor (1 - a_L).
// With a blend mode other than normal the colour follows the mode (BlendMode in image.hpp),
// alpha and the vectors as "over" (the layer's alpha is its share of the pixel's motion).
inline void over_px(const float* L, const float* f, const float* b, float* C, float* W, float* F, float* B,
                    BlendMode mode = BlendMode::Normal) {
    const float k = 1.0f - L[3];
    switch (mode) {
        case BlendMode::Normal:
            for (int c = 0; c < 4; ++c) C[c] = L[c] + k * C[c];
            break;
        case BlendMode::Multiply:
            for (int c = 0; c < 3; ++c) C[c] = L[c] * (1.0f - C[3]) + C[c] * k + L[c] * C[c];
            C[3] = L[3] + k * C[3];
            break;
        case BlendMode::Screen:
            for (int c = 0; c < 3; ++c) C[c] = L[c] + C[c] - L[c] * C[c];
            C[3] = L[3] + k * C[3];
            break;
        case BlendMode::Add:
            for (int c = 0; c < 3; ++c) C[c] = L[c] + C[c];
            C[3] = L[3] + k * C[3];
            break;
        default:  // the general form (image.hpp) on the unpremultiplied colours
            blend_general(mode, L, C);
            break;
    }
    if (!W) return;
    if (!f) {
        *W *= k;
        for (int c = 0; c < 2; ++c) { F[c] *= k; B[c] *= k; }
        return;
    }
    *W = L[3] + k * *W;
    for (int c = 0; c < 2; ++c) {
        F[c] = L[3] * f[c] + k * F[c];
        B[c] = L[3] * b[c] + k * B[c];
    }
}
// The composite's vectors at the end: V / W, the moving layers' vectors weighted by their
// visible share (zero where none shows).
inline void divide_by_share(float W, float* F, float* B) {
    const float k = W > 1e-6f ? 1.0f / W : 0.0f;
    for (int c = 0; c < 2; ++c) { F[c] *= k; B[c] *= k; }
}

}  // namespace
}  // namespace dyntex::render
