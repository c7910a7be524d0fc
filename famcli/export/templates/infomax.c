/* Infomax: inputs standardised, x' = (x - ${offset}) / ${scale}; h = W x' over ${n_units} novelty units;
 * familiarity = -sum_i |h_i| (thesis eqs. 2-4), in double.
 *
 * x' is computed once per view (not once per unit: the same double values). The window step scores
 * every window in float32 first (LANES partial sums per unit, one fixed order that vectorises without
 * reassociating), with an error bound (gamma_n of the sums, the rounding of x', the weights' L1 norms);
 * the windows that bound cannot tell from the best are then scored exactly (infomax_exact). */
#define MEMORY_SCRATCH_BYTES (ALIGN8((size_t)${P_UP}_VECTOR_LEN * sizeof(double)) + ALIGN8((size_t)${P_UP}_VECTOR_LEN * sizeof(float)))

/* -sum_i |sum_j W_ij x'_j| in double, x' given (double, VECTOR_LEN values) */
static double infomax_exact(const double *xs)
{
    double total = 0.0;
    int i, j;
    for (i = 0; i < ${P_UP}_N_UNITS; i++) {
        double h = 0.0;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) h += WEIGHT(i, j) * xs[j];
        total += fabs(h);
    }
    return 0.0 - total;
}

double ${P}_familiarity(const float *vector)
{
    double total = 0.0;
    int i, j;
    for (i = 0; i < ${P_UP}_N_UNITS; i++) {
        double h = 0.0;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++)
            h += WEIGHT(i, j) * (((double)vector[j] - INFOMAX_OFFSET) / INFOMAX_SCALE);
        total += fabs(h);
    }
    return 0.0 - total;
}

#if WEIGHTS_UINT8
/* uint8 weights: the exact double score, with x' computed once */
static double fast_familiarity(const float *vector, void *scratch, double *error_bound)
{
    double *xs = (double *)scratch;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) xs[j] = ((double)vector[j] - INFOMAX_OFFSET) / INFOMAX_SCALE;
    *error_bound = 0.0;
    return infomax_exact(xs);
}
#else
/* sum_j w_j x_j in float32: LANES partial sums, the lanes pairwise, then the tail */
static float dot32(const float *w, const float *x)
{
    float acc[LANES], tail = 0.0f;
    int j, l;
    for (l = 0; l < LANES; l++) acc[l] = 0.0f;
    for (j = 0; j + LANES <= ${P_UP}_VECTOR_LEN; j += LANES)
        for (l = 0; l < LANES; l++) acc[l] += w[j + l] * x[j + l];
    for (; j < ${P_UP}_VECTOR_LEN; j++) tail += w[j] * x[j];
    for (l = LANES / 2; l >= 1; l /= 2)
        for (j = 0; j < l; j++) acc[j] += acc[j + l];
    return acc[0] + tail;
}

/* The float32 familiarity, and in *error_bound how far the exact one can be from it. */
static double fast_familiarity(const float *vector, void *scratch, double *error_bound)
{
    float *x32 = (float *)((unsigned char *)scratch + ALIGN8((size_t)${P_UP}_VECTOR_LEN * sizeof(double)));
    const float offset = (float)INFOMAX_OFFSET, inv = (float)(1.0 / INFOMAX_SCALE);
    const double u = 5.9604644775390625e-08; /* 2^-24 */
    const double n = SUM_DEPTH;
    double total = 0.0, spread = 0.0;
    int i, j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) { /* |x'_j| and its rounding, bounded by m_j */
        double m = (fabs((double)vector[j]) + fabs(INFOMAX_OFFSET)) / INFOMAX_SCALE;
        x32[j] = (vector[j] - offset) * inv;
        spread += (double)WEIGHTS_L1_[j] * m;
    }
    for (i = 0; i < ${P_UP}_N_UNITS; i++) total += fabs((double)dot32(WEIGHTS_ + (size_t)i * ${P_UP}_VECTOR_LEN, x32));
    /* sum_i |h32_i - h_i| <= (gamma_n + 4u) sum_i sum_j |W_ij| m_j (1 % added), plus the double sums' own rounding */
    *error_bound = 1.01 * (n * u / (1.0 - n * u) + 4.0 * u) * spread + 1e-300 + ${P_UP}_N_UNITS * 2.3e-16 * total;
    return 0.0 - total;
}
#endif

/* The exact familiarity of a window the float32 scores could not rank (scratch as fast_familiarity). */
static double exact_familiarity(const float *vector, void *scratch)
{
    double *xs = (double *)scratch;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) xs[j] = ((double)vector[j] - INFOMAX_OFFSET) / INFOMAX_SCALE;
    return infomax_exact(xs);
}
