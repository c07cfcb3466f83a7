/* The encoder: quantization (plant_outputs) and optional seeded measurement noise on a fixed
 * time grid (docs/model.md, "Encoder").  Plain C, no FMI, no state: the noise of sample k is a
 * pure function of (noise_seed, k), so any communication step, an FMU state restored or a
 * serialized state read back gives the same sequence. */
#ifndef VSPHS_ENCODER_H
#define VSPHS_ENCODER_H

#include <stdint.h>

#include "vartable.h"

/* Standard normal number n(seed, k): two words of the SplitMix64 sequence started at
 * mix64(seed), read at positions 2k + 1 and 2k + 2, through Box-Muller. */
double encoder_gauss(int64_t seed, int64_t k);

/* The noise sample in force at time `elapsed` [s] since the start: k = floor(elapsed/T) with
 * T = noise_period (a millionth of T absorbs the master's rounding of t). */
int64_t encoder_sample_index(double elapsed, double noise_period);

/* With noise_std > 0, angle_meas = quantize(phi + noise_std*n(noise_seed, k)) at `elapsed`;
 * with noise_std = 0 angle_meas is left as plant_outputs set it. */
void encoder_apply_noise(Vars *v, double phi, double elapsed);

#endif
