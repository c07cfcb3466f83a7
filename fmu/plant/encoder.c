#include "encoder.h"

#include <math.h>

static const double TWO_PI = 6.283185307179586476925286766559;

/* SplitMix64's output function (Steele, Lea and Flood 2014): a bijective mix of 64 bits. */
static uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* Word i >= 1 of the SplitMix64 sequence that starts at state `key`. */
static uint64_t word(uint64_t key, uint64_t i) {
    return mix64(key + i * 0x9E3779B97F4A7C15ull);
}

double encoder_gauss(int64_t seed, int64_t k) {
    const uint64_t key = mix64((uint64_t)seed);
    const uint64_t i = 2u * (uint64_t)k;
    /* u1 in (0, 1] keeps the logarithm finite, u2 in [0, 1): 53-bit uniforms */
    const double u1 = ((double)(word(key, i + 1u) >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = (double)(word(key, i + 2u) >> 11) * 0x1.0p-53;
    return sqrt(-2.0 * log(u1)) * cos(TWO_PI * u2);
}

int64_t encoder_sample_index(double elapsed, double noise_period) {
    return (int64_t)floor(elapsed / noise_period + 1e-6);
}

void encoder_apply_noise(Vars *v, double phi, double elapsed) {
    if (!(v->noise_std > 0.0)) return;
    const int64_t k = encoder_sample_index(elapsed, v->noise_period);
    const double y = phi + v->noise_std * encoder_gauss(v->noise_seed, k);
    if (v->encoder_ppr > 0) {
        const double q = TWO_PI / (4.0 * v->encoder_ppr);
        v->angle_meas = q * floor(y / q + 0.5);
    } else {
        v->angle_meas = y;
    }
}
