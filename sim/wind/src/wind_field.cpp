// WindField (method.md 3.3): a periodic stochastic or harmonic wind, and the drag of eq. (4).
//
// Both kinds reduce, at a point x, to a truncated Fourier series in time over the loop's
// harmonics:  U(x, t) = U0 + sum_k Re( A_k(x) e^{i 2 pi k t / T} ),  A_k in C^2 (image axes),
// so U is periodic in t by construction. Only the requested points are ever evaluated.
#include "dyntex/wind/wind_field.hpp"

#include <glm/geometric.hpp>
#include <kissfft/kissfft.hh>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <random>
#include <string>

namespace dyntex {

namespace {

constexpr double kPi = 3.14159265358979323846;
/// Spatial Fourier features shared by all harmonics of a stochastic field. 64 quasi-random
/// wave vectors reproduce the Gaussian correlation to a few hundredths at any distance.
constexpr int kFeatures = 64;
/// Points evaluated together so that the inner loops vectorise over points.
constexpr std::size_t kBlock = 32;

using cpx = std::complex<double>;

/// Standard normal from two 53-bit uniforms (Box-Muller): std::normal_distribution's output is
/// implementation-defined, this is the same on every platform for a given seed.
class Normal {
public:
    explicit Normal(unsigned long long seed) : rng_(seed) {}
    double uniform() {  // in (0, 1)
        return (static_cast<double>(rng_() >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    }
    double operator()() {
        const double u1 = uniform(), u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
    }

private:
    std::mt19937_64 rng_;
};

glm::dvec2 unit_from_degrees(double deg) {
    const double a = deg * kPi / 180.0;
    return {std::cos(a), std::sin(a)};
}

/// t reduced to [0, T): fmod is exact, so U(x, t) and U(x, t + T) see the same phase.
double wrap_time(double t, double period) {
    double tau = std::fmod(t, period);
    if (tau < 0) tau += period;
    return tau;
}

Error bad(const std::string& where, const std::string& message) { return Error{"", where, message, 1}; }

bool finite(double v) { return std::isfinite(v); }

/// re + i im [i] = sum_m (cr_m + i ci_m)(c + i s)[m * n + i]: one row's spatial sum at n points.
/// N > 0 fixes n = N at compile time. Each point's sum runs over m in the same order whatever n,
/// so a point's value does not depend on which points share its block.
template <std::size_t N>
void feature_sum(std::size_t n_rt, const double* cr, const double* ci, const double* c, const double* s,
                 double* re, double* im) {
    const std::size_t n = N > 0 ? N : n_rt;
    for (std::size_t i = 0; i < n; ++i) re[i] = im[i] = 0;
    for (std::size_t m = 0; m < static_cast<std::size_t>(kFeatures); ++m) {
        const double a = cr[m], b = ci[m];
        const double* cm = c + m * n;
        const double* sm = s + m * n;
        for (std::size_t i = 0; i < n; ++i) {
            re[i] += a * cm[i] - b * sm[i];
            im[i] += a * sm[i] + b * cm[i];
        }
    }
}

}  // namespace

struct WindField::Impl {
    WindKind kind = WindKind::None;
    double period = 1;           ///< s
    double ppm = 1;              ///< px/m
    glm::dvec2 mean{0, 0};       ///< m/s, image axes
    std::vector<int> k;          ///< harmonic numbers carried (ascending for stochastic)

    // Stochastic: A_k(x) = d0 a_k(x) + n0 b_k(x), a_k, b_k = sum_m c_{k,m} e^{i kappa_m . x}.
    glm::dvec2 d0{1, 0}, n0{0, 1};
    std::vector<double> kappa_x, kappa_y;  ///< rad/m, kFeatures each
    /// Per carried harmonic r, rows 2r (along d0) and 2r+1 (across): kFeatures coefficients.
    std::vector<double> coef_re, coef_im;

    // Harmonic: A_k(x) = a e^{i (phase - 2 pi k s(x) / T)} e, s(x) = (x . d0) / travel_speed.
    std::vector<double> amp, phase;        ///< m/s, rad
    std::vector<glm::dvec2> dir;           ///< unit, image axes
    double travel_speed = 0;               ///< m/s; 0 = uniform

    /// Complex amplitudes at n <= kBlock points: ax/ay[r * n + i] for carried harmonic r.
    void amplitudes(const glm::dvec2* pts, std::size_t n, std::vector<cpx>& ax, std::vector<cpx>& ay) const;
};

void WindField::Impl::amplitudes(const glm::dvec2* pts, std::size_t n, std::vector<cpx>& ax,
                                 std::vector<cpx>& ay) const {
    const std::size_t nk = k.size();
    ax.assign(nk * n, cpx(0, 0));
    ay.assign(nk * n, cpx(0, 0));
    if (kind == WindKind::Harmonic) {
        for (std::size_t r = 0; r < nk; ++r)
            for (std::size_t i = 0; i < n; ++i) {
                double ph = phase[r];
                if (travel_speed > 0) {
                    // Delay s = (x . d0) / c of a wave travelling at c along d0 (x in metres).
                    const double s = glm::dot(pts[i] / ppm, d0) / travel_speed;
                    ph -= 2.0 * kPi * static_cast<double>(k[r]) * wrap_time(s, period) / period;
                }
                const cpx a = std::polar(amp[r], ph);
                ax[r * n + i] = a * dir[r].x;
                ay[r * n + i] = a * dir[r].y;
            }
        return;
    }
    if (kind != WindKind::Stochastic || nk == 0) return;
    // Feature values e^{i kappa_m . x} at the block's points, [m * n + i].
    const std::size_t M = kFeatures;
    std::vector<double> c(M * n), s(M * n);
    for (std::size_t m = 0; m < M; ++m)
        for (std::size_t i = 0; i < n; ++i) {
            const double arg = (kappa_x[m] * pts[i].x + kappa_y[m] * pts[i].y) / ppm;
            c[m * n + i] = std::cos(arg);
            s[m * n + i] = std::sin(arg);
        }
    for (std::size_t row = 0; row < 2 * nk; ++row) {
        double re[kBlock], im[kBlock];
        if (n == kBlock)  // full blocks: a fixed trip count the compiler vectorises
            feature_sum<kBlock>(kBlock, &coef_re[row * M], &coef_im[row * M], c.data(), s.data(), re, im);
        else
            feature_sum<0>(n, &coef_re[row * M], &coef_im[row * M], c.data(), s.data(), re, im);
        const glm::dvec2 e = (row % 2 == 0) ? d0 : n0;
        const std::size_t r = row / 2;
        for (std::size_t i = 0; i < n; ++i) {
            const cpx v(re[i], im[i]);
            ax[r * n + i] += v * e.x;
            ay[r * n + i] += v * e.y;
        }
    }
}

Result<WindField> WindField::make(const WindParams& p, double period_s, double pixels_per_metre) {
    if (!finite(period_s) || period_s <= 0) return bad("/loop/period", "the loop period must be a positive number of seconds");
    if (!finite(pixels_per_metre) || pixels_per_metre <= 0)
        return bad("/scale/pixels_per_metre", "pixels per metre must be positive");
    if (!finite(p.mean_speed) || p.mean_speed < 0) return bad("/wind/mean_speed", "the mean wind speed must be >= 0 m/s");
    if (!finite(p.direction_deg)) return bad("/wind/direction", "the wind direction must be a number of degrees");

    auto impl = std::make_shared<Impl>();
    impl->kind = p.kind;
    impl->period = period_s;
    impl->ppm = pixels_per_metre;
    impl->d0 = unit_from_degrees(p.direction_deg);
    impl->n0 = {-impl->d0.y, impl->d0.x};
    if (p.kind == WindKind::None) return WindField(std::move(impl));
    impl->mean = p.mean_speed * impl->d0;

    if (p.kind == WindKind::Harmonic) {
        if (!finite(p.travel_speed) || p.travel_speed < 0)
            return bad("/wind/travel_speed", "the travel speed must be >= 0 m/s (0 = uniform)");
        impl->travel_speed = p.travel_speed;
        for (std::size_t h = 0; h < p.harmonics.size(); ++h) {
            const WindHarmonic& w = p.harmonics[h];
            const std::string at = "/wind/harmonics/" + std::to_string(h);
            if (w.k < 1) return bad(at + "/k", "the harmonic number k must be >= 1 (frequency k / T)");
            if (!finite(w.amplitude)) return bad(at + "/amplitude", "the amplitude must be a number (m/s)");
            if (!finite(w.phase)) return bad(at + "/phase", "the phase must be a number (rad)");
            if (!finite(w.direction_deg)) return bad(at + "/direction", "the direction must be a number of degrees");
            impl->k.push_back(w.k);
            impl->amp.push_back(w.amplitude);
            impl->phase.push_back(w.phase);
            impl->dir.push_back(unit_from_degrees(w.direction_deg));
        }
        return WindField(std::move(impl));
    }

    // Stochastic.
    if (!finite(p.turbulence_intensity) || p.turbulence_intensity < 0)
        return bad("/wind/turbulence", "the turbulence intensity (sigma / mean) must be >= 0");
    if (!finite(p.correlation_length) || p.correlation_length <= 0)
        return bad("/wind/correlation_length", "the correlation length must be > 0 m");
    if (!finite(p.direction_spread_deg) || p.direction_spread_deg < 0 || p.direction_spread_deg >= 90)
        return bad("/wind/direction_spread", "the gust direction spread must be in [0, 90) degrees");
    if (!finite(p.max_frequency_hz) || p.max_frequency_hz <= 0)
        return bad("/wind/spectrum/max_hz", "the highest wind frequency must be > 0 Hz");
    if (p.spectrum == WindSpectrum::Kaimal && (!finite(p.cutoff_hz) || p.cutoff_hz <= 0))
        return bad("/wind/spectrum/cutoff_hz", "the spectrum's cut-off must be > 0 Hz");
    if (p.spectrum == WindSpectrum::BandLimited &&
        (!finite(p.band_low_hz) || !finite(p.band_high_hz) || p.band_low_hz < 0 || p.band_high_hz <= p.band_low_hz))
        return bad("/wind/spectrum", "the band needs 0 <= low_hz < high_hz");

    // sigma_u = I * mean along the wind; across it sigma_v = mean * tan(spread), so that the gust
    // direction atan(v / mean) has about the requested standard deviation.
    const double sigma_u = p.turbulence_intensity * p.mean_speed;
    const double sigma_v = p.mean_speed * std::tan(p.direction_spread_deg * kPi / 180.0);

    // Temporal spectrum at the loop's harmonics f_k = k / T up to max_hz:
    //   Kaimal-like: S(f) = 1 for f <= f_c, (f / f_c)^(-5/3) above; band: S = 1 in [low, high].
    // Harmonic k carries variance sigma^2 S_k / sum S (so the total is exactly sigma^2).
    // (Counted in double first: max_hz x T beyond int's range wrapped to a negative count. The
    // schema's bounds, 1000 Hz and an hour, give at most 3.6 million.)
    const double harmonics = std::floor(p.max_frequency_hz * period_s * (1 + 1e-12));
    if (!(harmonics <= 4e6))
        return bad("/wind/spectrum/max_hz", "max_hz " + figure(p.max_frequency_hz) + " Hz over a loop of " + figure(period_s) +
                                                " s asks for " + figure(harmonics) + " harmonics; at most 4 million");
    const int K = static_cast<int>(harmonics);
    std::vector<double> S(static_cast<std::size_t>(std::max(K, 0)) + 1, 0.0);
    double sum_s = 0;
    for (int k = 1; k <= K; ++k) {
        const double f = k / period_s;
        double v;
        if (p.spectrum == WindSpectrum::Kaimal)
            v = f <= p.cutoff_hz ? 1.0 : std::pow(f / p.cutoff_hz, -5.0 / 3.0);
        else
            v = (f >= p.band_low_hz * (1 - 1e-12) && f <= p.band_high_hz * (1 + 1e-12)) ? 1.0 : 0.0;
        S[static_cast<std::size_t>(k)] = v;
        sum_s += v;
    }
    if ((sigma_u > 0 || sigma_v > 0) && sum_s <= 0) {
        if (K < 1)
            return bad("/wind/spectrum/max_hz", "max_hz " + figure(p.max_frequency_hz) +
                                                    " Hz is below the loop's lowest frequency 1/T = " +
                                                    figure(1 / period_s) + " Hz: no harmonic can carry the gusts");
        return bad("/wind/spectrum", "the band contains no harmonic of the loop frequency 1/T = " +
                                         figure(1 / period_s) + " Hz (below max_hz)");
    }

    Normal normal(p.seed);
    // Spatial correlation rho(r) = exp(-r^2 / L^2) = E[cos(kappa . r)] for kappa ~ N(0, 2/L^2 I).
    // Quasi-random wave vectors: stratified radial quantiles, golden-angle directions, with a
    // random offset and rotation per seed (far smaller error than plain Monte Carlo).
    const double off_r = normal.uniform(), off_a = normal.uniform();
    const double golden = 0.6180339887498949;
    const double sk = std::sqrt(2.0) / p.correlation_length;
    impl->kappa_x.resize(kFeatures);
    impl->kappa_y.resize(kFeatures);
    for (int m = 0; m < kFeatures; ++m) {
        const double u = (m + off_r) / kFeatures;
        const double rad = sk * std::sqrt(-2.0 * std::log1p(-u));  // Rayleigh quantile
        double frac = m * golden + off_a;
        frac -= std::floor(frac);
        const double ang = 2 * kPi * frac;
        impl->kappa_x[static_cast<std::size_t>(m)] = rad * std::cos(ang);
        impl->kappa_y[static_cast<std::size_t>(m)] = rad * std::sin(ang);
    }
    // Coefficients c_{k,m} ~ CN(0, 1) scaled by sqrt(2) sigma_k / sqrt(M): E|A_k|^2 / 2 = sigma_k^2,
    // the time variance harmonic k contributes. Drawn for every k up to K (carried or not) so that
    // a changed band or cut-off does not reshuffle the others.
    for (int k = 1; k <= K; ++k) {
        const double w = S[static_cast<std::size_t>(k)] / (sum_s > 0 ? sum_s : 1);
        const double scale_u = std::sqrt(2.0 * w / kFeatures) * sigma_u * std::sqrt(0.5);
        const double scale_v = std::sqrt(2.0 * w / kFeatures) * sigma_v * std::sqrt(0.5);
        const bool carried = w > 0 && (sigma_u > 0 || sigma_v > 0);
        if (carried) impl->k.push_back(k);
        for (int comp = 0; comp < 2; ++comp) {
            const double sc = comp == 0 ? scale_u : scale_v;
            for (int m = 0; m < kFeatures; ++m) {
                const double re = normal(), im = normal();
                if (carried) {
                    impl->coef_re.push_back(sc * re);
                    impl->coef_im.push_back(sc * im);
                }
            }
        }
    }
    return WindField(std::move(impl));
}

double WindField::period() const { return impl_->period; }

glm::dvec2 WindField::velocity(glm::dvec2 p_px, double t) const {
    const Impl& w = *impl_;
    glm::dvec2 u = w.mean;
    if (w.k.empty()) return u;
    std::vector<cpx> ax, ay;
    w.amplitudes(&p_px, 1, ax, ay);
    const double tau = wrap_time(t, w.period) / w.period;
    for (std::size_t r = 0; r < w.k.size(); ++r) {
        // Phase 2 pi frac(k tau): exact multiples of the period drop out before the sin/cos.
        double ph = static_cast<double>(w.k[r]) * tau;
        ph -= std::floor(ph);
        const cpx e = std::polar(1.0, 2.0 * kPi * ph);
        u.x += (ax[r] * e).real();
        u.y += (ay[r] * e).real();
    }
    return u;
}

void WindField::sample_uniform(const std::vector<glm::dvec2>& points_px, int n_times,
                               std::vector<glm::dvec2>& out) const {
    const Impl& w = *impl_;
    const std::size_t np = points_px.size();
    const std::size_t nt = n_times > 0 ? static_cast<std::size_t>(n_times) : 0;
    out.assign(np * nt, w.mean);
    if (np == 0 || nt == 0 || w.k.empty()) return;
    // One inverse DFT per point gives u + i v at once: with A^x, A^y the harmonic amplitudes,
    //   Z[k mod n] += (A^x + i A^y) / 2,  Z[-k mod n] += (conj A^x + i conj A^y) / 2,
    //   z_j = sum_k Z_k e^{+i 2 pi k j / n} = u(t_j) + i v(t_j)  (folding = exact aliasing).
    const kissfft<double> fft(nt, true);
    std::vector<cpx> Z(nt), z(kBlock * nt), ax, ay;
    const std::size_t nk = w.k.size();
    for (std::size_t b0 = 0; b0 < np; b0 += kBlock) {
        const std::size_t n = std::min(kBlock, np - b0);
        w.amplitudes(&points_px[b0], n, ax, ay);
        for (std::size_t i = 0; i < n; ++i) {
            std::fill(Z.begin(), Z.end(), cpx(0, 0));
            for (std::size_t r = 0; r < nk; ++r) {
                const cpx a = ax[r * n + i], b = ay[r * n + i];
                const std::size_t kp = static_cast<std::size_t>(w.k[r]) % nt;
                const std::size_t km = (nt - kp) % nt;
                // Written out: std::complex's operator* goes through __muldc3 (NaN handling).
                Z[kp] += cpx(0.5 * (a.real() - b.imag()), 0.5 * (a.imag() + b.real()));
                Z[km] += cpx(0.5 * (a.real() + b.imag()), 0.5 * (b.real() - a.imag()));
            }
            fft.transform(Z.data(), &z[i * nt]);
        }
        // Time-major output: write the block's points as contiguous runs per time.
        for (std::size_t j = 0; j < nt; ++j)
            for (std::size_t i = 0; i < n; ++i) out[j * np + b0 + i] += glm::dvec2(z[i * nt + j].real(), z[i * nt + j].imag());
    }
}

std::vector<double> bone_drag_per_cd(const WindField& w, const RigData& rig, int n_times, double air_density) {
    const std::size_t nb = rig.bones.size();
    const std::size_t nt = n_times > 0 ? static_cast<std::size_t>(n_times) : 0;
    std::vector<glm::dvec2> mid(nb), normal(nb, glm::dvec2(0, 0));
    for (std::size_t b = 0; b < nb; ++b) {
        const Bone& bone = rig.bones[b];
        const glm::dvec2 a = rig.nodes[static_cast<std::size_t>(bone.from)].pos;
        const glm::dvec2 c = rig.nodes[static_cast<std::size_t>(bone.to)].pos;
        mid[b] = 0.5 * (a + c);
        const double len = glm::length(c - a);
        if (len > 0) {
            const glm::dvec2 d = (c - a) / len;
            normal[b] = {-d.y, d.x};  // zero-length bones feel no drag
        }
    }
    std::vector<glm::dvec2> u;
    w.sample_uniform(mid, n_times, u);
    std::vector<double> q(nb * nt);
    // Eq. (4) without C_d: q = 1/2 rho_a U_n |U_n|, U_n = U . n_b (method.md 3.3).
    for (std::size_t b = 0; b < nb; ++b)
        for (std::size_t j = 0; j < nt; ++j) {
            const double un = glm::dot(u[j * nb + b], normal[b]);
            q[b * nt + j] = 0.5 * air_density * un * std::abs(un);
        }
    return q;
}

}  // namespace dyntex
