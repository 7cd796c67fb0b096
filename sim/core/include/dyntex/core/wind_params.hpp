#pragma once
// WindParams: setup data for the wind (method.md 3.3), as the shot file gives it.
#include <glm/vec2.hpp>
#include <string>
#include <vector>

namespace dyntex {

enum class WindKind { Stochastic, Harmonic, None };
enum class WindSpectrum { Kaimal, BandLimited };

/// One sinusoid of a harmonic wind: speed += amplitude * cos(2 pi k t / T + phase) along direction.
struct WindHarmonic {
    int k = 1;                  ///< harmonic number: frequency = k / T
    double amplitude = 0;       ///< m/s
    double phase = 0;           ///< rad
    double direction_deg = 0;   ///< degrees, 0 = +x (to the right), 90 = +y (down the picture)
};

struct WindParams {
    WindKind kind = WindKind::Stochastic;
    double mean_speed = 3.0;        ///< m/s; also the reference wind speed of the groups' A0
    double direction_deg = 0.0;     ///< degrees in image axes: 0 blows towards +x (right), 90 towards +y (down)
    double air_density = 1.2;       ///< kg/m^3, rho_a
    // Stochastic field
    double turbulence_intensity = 0.3;  ///< sigma / mean_speed
    WindSpectrum spectrum = WindSpectrum::Kaimal;
    double cutoff_hz = 0.2;         ///< Hz: Kaimal-like spectrum flat below, f^-5/3 above
    double band_low_hz = 0.1;       ///< Hz: band-limited spectrum's lower edge
    double band_high_hz = 1.0;      ///< Hz: its upper edge
    double max_frequency_hz = 6.0;  ///< Hz: highest harmonic synthesised
    double correlation_length = 2.0;  ///< m, spatial correlation length of the gusts
    double direction_spread_deg = 15; ///< degrees, standard deviation of gust direction
    unsigned long long seed = 1;
    // Harmonic wind
    std::vector<WindHarmonic> harmonics;
    double travel_speed = 0;        ///< m/s: >0 makes the harmonics travel along direction_deg
};

}  // namespace dyntex
