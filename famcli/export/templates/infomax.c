/* Infomax: inputs standardised, x' = (x - ${offset}) / ${scale}; h = W x' over ${n_units} novelty units;
 * familiarity = -sum_i |h_i| (thesis eqs. 2-4), in double.
 *
 * The window step computes x' once per window (not once per unit: the same double values; the public
 * familiarity below, which has no work buffer, divides inline). It scores a
 * chunk of windows in float32 first: the weights are stored input-major (input j's weight of every unit,
 * then input j + 1's), so the inner loop runs across units (one sequential sum per unit, which compilers
 * vectorise on SSE/AVX and NEON without reassociating), with an error bound (gamma_n of the sums, the
 * rounding of x', each input's weights' L1 norm); the windows that bound cannot tell from the best are
 * then scored exactly (infomax_exact). */
#define UNIT_BLOCK 16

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
static void fast_familiarities(const float *X, int count, void *scratch, double *scores, double *errors)
{
    double *xs = (double *)scratch;
    int c, j;
    for (c = 0; c < count; c++) {
        const float *x = X + (size_t)c * ${P_UP}_VECTOR_LEN;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) xs[j] = ((double)x[j] - INFOMAX_OFFSET) / INFOMAX_SCALE;
        scores[c] = infomax_exact(xs);
        errors[c] = 0.0;
    }
}
#else
/* sum_i |sum_j W_ij x_j| in float32 units, for units [i0, i0 + nb), nb <= UNIT_BLOCK: four lanes of four
 * units for a whole block, each unit's sum in input order. */
static double abs_units32(const float *x, int i0, int nb)
{
    const float *w = WEIGHTS_ + i0;
    float h[UNIT_BLOCK];
    double total = 0.0;
    int j, l;
    if (nb == UNIT_BLOCK) {
        f4 a0 = f4_set(0.0f), a1 = a0, a2 = a0, a3 = a0;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++, w += ${P_UP}_N_UNITS) {
            f4 xj = f4_set(x[j]);
            a0 = F4_ADD(a0, F4_MUL(f4_load(w), xj));
            a1 = F4_ADD(a1, F4_MUL(f4_load(w + 4), xj));
            a2 = F4_ADD(a2, F4_MUL(f4_load(w + 8), xj));
            a3 = F4_ADD(a3, F4_MUL(f4_load(w + 12), xj));
        }
        f4_store(h, a0);
        f4_store(h + 4, a1);
        f4_store(h + 8, a2);
        f4_store(h + 12, a3);
    } else {
        for (l = 0; l < nb; l++) h[l] = 0.0f;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++, w += ${P_UP}_N_UNITS)
            for (l = 0; l < nb; l++) h[l] += w[l] * x[j];
    }
    for (l = 0; l < nb; l++) total += fabs((double)h[l]);
    return total;
}

/* abs_units32 of two windows at once: each weight is loaded once for both (the same sums, in the same order). */
static void abs_units32_pair(const float *xa, const float *xb, int i0, int nb, double *ta, double *tb)
{
    const float *w = WEIGHTS_ + i0;
    float ha[UNIT_BLOCK], hb[UNIT_BLOCK];
    int j, l;
    if (nb == UNIT_BLOCK) {
        dot16_pair(w, ${P_UP}_N_UNITS, ${P_UP}_VECTOR_LEN, xa, xb, ha, hb); /* (w x = x w: the same products) */
    } else {
        for (l = 0; l < nb; l++) ha[l] = hb[l] = 0.0f;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++, w += ${P_UP}_N_UNITS)
            for (l = 0; l < nb; l++) {
                ha[l] += w[l] * xa[j];
                hb[l] += w[l] * xb[j];
            }
    }
    *ta = *tb = 0.0;
    for (l = 0; l < nb; l++) {
        *ta += fabs((double)ha[l]);
        *tb += fabs((double)hb[l]);
    }
}

/* The float32 familiarities of `count` windows, and in errors how far the exact ones can be from them. */
static void fast_familiarities(const float *X, int count, void *scratch, double *scores, double *errors)
{
    float *x32 = (float *)((unsigned char *)scratch + ALIGN8((size_t)${P_UP}_VECTOR_LEN * sizeof(double)));
    const float offset = (float)INFOMAX_OFFSET, inv = (float)(1.0 / INFOMAX_SCALE);
    const double u = 5.9604644775390625e-08; /* 2^-24 */
    const double n = ${P_UP}_VECTOR_LEN + 1.0; /* a sequential sum and its products */
    int c, i, j;
    for (c = 0; c < count; c++) { /* x' of every window, and its error bound */
        const float *x = X + (size_t)c * ${P_UP}_VECTOR_LEN;
        float *xc = x32 + (size_t)c * ${P_UP}_VECTOR_LEN;
        double spread = 0.0;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) { /* |x'_j| and its rounding, bounded by m_j */
            double m = (fabs((double)x[j]) + fabs(INFOMAX_OFFSET)) / INFOMAX_SCALE;
            xc[j] = (x[j] - offset) * inv;
            spread += (double)WEIGHTS_L1_[j] * m;
        }
        errors[c] = spread;
        scores[c] = 0.0;
    }
    for (c = 0; c < count; c += 2) { /* two windows to a pass over the weights */
        const float *xa = x32 + (size_t)c * ${P_UP}_VECTOR_LEN;
        for (i = 0; i < ${P_UP}_N_UNITS; i += UNIT_BLOCK) {
            int nb = ${P_UP}_N_UNITS - i < UNIT_BLOCK ? ${P_UP}_N_UNITS - i : UNIT_BLOCK;
            double ta, tb;
            if (c + 1 < count) {
                abs_units32_pair(xa, xa + ${P_UP}_VECTOR_LEN, i, nb, &ta, &tb);
                scores[c + 1] += tb;
            } else {
                ta = abs_units32(xa, i, nb);
            }
            scores[c] += ta;
        }
    }
    for (c = 0; c < count; c++) {
        double total = scores[c], spread = errors[c];
        scores[c] = 0.0 - total;
        /* sum_i |h32_i - h_i| <= (gamma_n + 4u) sum_i sum_j |W_ij| m_j (1 % added), and the double sums' rounding */
        errors[c] = 1.01 * (n * u / (1.0 - n * u) + 4.0 * u) * spread + 1e-300 + ${P_UP}_N_UNITS * 2.3e-16 * total;
    }
}
#endif

/* The exact familiarity of a window the float32 scores could not rank (scratch as fast_familiarities). */
static double exact_familiarity(const float *vector, void *scratch)
{
    double *xs = (double *)scratch;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) xs[j] = ((double)vector[j] - INFOMAX_OFFSET) / INFOMAX_SCALE;
    return infomax_exact(xs);
}
